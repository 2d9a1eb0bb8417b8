"""Particle collisions (paper eqs. 7–9) and straight walls.

Broad phase: a uniform grid rebuilt each step (counting sort of the colliding particles into
cells of size ≥ 2·r_max·(1 + margin), their positions and radii copied in cell order), so finding
contacts costs O(N), not O(N²): each cell is paired with itself and half of its neighbours (a
half stencil: every pair of cells once — 4 in 2D, 13 in 3D), reading contiguous runs of slots. Narrow phase: every pair closer
than (r_i + r_j)(1 + margin) that is not joined by a rod is a candidate. Resolution, in a fixed
pair order (Gauss–Seidel), up to `contact_sweeps` sweeps, stopping after a sweep that changed
nothing (no overlap deeper than 1e-9 of the radii, no approach reversed, no wall crossed):
  1. the overlap is removed along the current line of centres, split by inverse mass (eq. 7;
     a particle with any supported component is immovable);
  2. the normal velocity components follow eqs. 8–9 with the restitution Cr, for approaching
     pairs only; tangential components are unchanged. The normal is the line of centres at the
     instant of contact, found by solving |d0 + τ(d1 − d0)| = r_i + r_j for τ in [0, 1] (d0, d1:
     centre offsets at the start and end of the step), so the result does not depend on how deep
     the pair overlapped by the end of the step.
Energy: every pair resolution and wall reflection that acts adds to `led.diss_contacts` the
mechanical energy it removed: the change of kinetic energy, gravity potential and the strain
energy of the rods at the particles it moved (`local_energy` before and after), so the ledger
closes whatever the overlap removal did to positions (docs/numerics.md).
Every function takes the plan P and the groups it uses: st (x, v, x_prev), pt (radius, fixed),
rods (the adjacency: joined pairs do not collide), cs (the grid, pairs, restitution, walls).
"""
import taichi as ti

from engine.core.access import declares, stage
from engine.core.kernels.forces import material_of

BLOCK = 4096   # particles per bounding-box block (one atomic per block, not per particle)


@ti.func
def cell_of(P: ti.template(), cs: ti.template(), p):
    """Cell index of a point; the grid has one empty cell of padding on every side, so the
    neighbours of an occupied cell always exist. Cells run x fastest, then y (then z)."""
    q = (p - cs.origin[None]) / cs.h[None]
    c = 0
    for k in ti.static(range(P.dim)):
        kk = ti.static(P.dim - 1 - k)           # the slowest axis first
        ck = ti.max(1, ti.min(ti.cast(ti.floor(q[kk]), ti.i32), cs.nc[kk] - 2))
        c = c * cs.nc[kk] + ck
    return c


@ti.func
def build_grid(P: ti.template(), st: ti.template(), pt: ti.template(), cs: ti.template()):
    """Counting sort of the colliding particles into cells: cell_start[c] .. cell_start[c + 1]
    are cell c's slots; slot q holds particle slot_id[q] with its position, radius and cell."""
    D = ti.static(P.dim)
    nc = cs.n[None]
    big = ti.cast(1e30, P.real)
    for b in range((nc + BLOCK - 1) // BLOCK):
        lo = ti.Vector([big] * D)
        hi = -lo
        for k in range(b * BLOCK, ti.min(nc, (b + 1) * BLOCK)):
            p = st.x[cs.idx[k]]
            lo = ti.min(lo, p)
            hi = ti.max(hi, p)
        for c in ti.static(range(D)):
            ti.atomic_min(cs.bb[c], lo[c])
        for c in ti.static(range(D)):
            ti.atomic_max(cs.bb[D + c], hi[c])
    for _ in range(1):
        lo = ti.Vector([cs.bb[c] for c in ti.static(range(D))])
        ext = ti.Vector([cs.bb[D + c] for c in ti.static(range(D))]) - lo
        # a position that is not finite (a run blowing up between two of the runner's checks):
        # no grid and no pairs this step, never a cell index out of bounds; the next check
        # reports the divergence
        live = cs.n[None]
        for c in ti.static(range(D)):
            if not (ext[c] >= 0 and ext[c] <= 1e30):     # NaN fails both
                live = 0
        if live == 0:
            lo = ti.Vector.zero(P.real, D)
            ext = ti.Vector.zero(P.real, D)
        cs.live[None] = live
        h = ti.max(cs.h_min[None], ti.cast(1e-12, P.real))
        while cells(P, ext, h) >= cs.cell_capacity:
            h *= 2
        cs.h[None] = h
        cs.origin[None] = lo - h
        for c in ti.static(range(D)):
            cs.nc[c] = ti.cast(ext[c] / h, ti.i32) + 3
        for c in ti.static(range(D)):
            cs.bb[c] = big
        for c in ti.static(range(D)):
            cs.bb[D + c] = -big
        cs.n_pairs[None] = 0
    ncell = 1
    for c in ti.static(range(D)):
        ncell *= cs.nc[c]
    for c in range(ncell):
        cs.cell_count[c] = 0
    nc = cs.live[None]
    for k in range(nc):
        c = cell_of(P, cs, st.x[cs.idx[k]])
        cs.cell_of[k] = c
        cs.cell_count[c] += 1
    for _ in range(1):  # exclusive prefix sum (serial: a single-iteration outer loop)
        acc = 0
        for c in range(ncell):
            cs.cell_start[c] = acc
            acc += cs.cell_count[c]
            cs.cell_count[c] = 0
        cs.cell_start[ncell] = acc
    for k in range(nc):
        i = cs.idx[k]
        c = cs.cell_of[k]
        q = cs.cell_start[c] + ti.atomic_add(cs.cell_count[c], 1)
        cs.slot_id[q] = i
        cs.slot_cell[q] = c
        cs.slot_x[q] = st.x[i]
        cs.slot_r[q] = pt.radius[i]
    if ti.static(not P.fused):
        # in parallel the slots within a cell come in thread order: sort each cell (a few
        # items) by particle index, so the pair and sweep order is reproducible run to run
        for c in range(ncell):
            s0 = cs.cell_start[c]
            for a in range(s0 + 1, cs.cell_start[c + 1]):
                q = a
                while q > s0 and cs.slot_id[q - 1] > cs.slot_id[q]:
                    _swap_slots(cs, q - 1, q)
                    q -= 1


@ti.func
def cells(P: ti.template(), ext, h):
    """Cells of a grid of spacing h over the extent ext, with a cell of padding on every side
    (counted in f64: a wide extent over a fine spacing would overflow an i32)."""
    n = ti.cast(1.0, ti.f64)
    for c in ti.static(range(P.dim)):
        n *= ti.floor(ti.cast(ext[c], ti.f64) / ti.cast(h, ti.f64)) + 3.0
    return n


@ti.func
def _swap_slots(cs: ti.template(), p, q):
    cs.slot_id[p], cs.slot_id[q] = cs.slot_id[q], cs.slot_id[p]
    cs.slot_x[p], cs.slot_x[q] = cs.slot_x[q], cs.slot_x[p]
    cs.slot_r[p], cs.slot_r[q] = cs.slot_r[q], cs.slot_r[p]     # same cell: slot_cell stays


@ti.func
def joined(rods: ti.template(), i, j):
    """True when a rod joins particles i and j (such pairs do not collide)."""
    found = 0
    for r in range(rods.begin[i], rods.begin[i + 1]):
        if rods.j[r] == j:
            found = 1
    for k in range(rods.end_start[i], rods.end_start[i + 1]):
        if rods.i[rods.adj_end[k]] == j:
            found = 1
    return found


@ti.func
def _scan_slot(P: ti.template(), rods: ti.template(), cs: ti.template(), a, mode: ti.template(), first):
    """The candidates of slot a: the later particles of its own cell and its east neighbour, the
    three cells of the row above (and in 3D the nine cells of the layer above): a half stencil,
    every pair of cells once; in cell order each is one contiguous run of slots, and the runs are
    scanned as ONE loop (a loop per run made the serial disc step 9% slower: fpm bench
    --against, disc_box). mode 0 counts them; mode 1 writes them from pair slot `first` on;
    mode 2 takes pair slots from the global counter (serial layout)."""
    grow = 1 + cs.margin  # near pairs too: a correction elsewhere may push them together
    R = ti.static(2 if P.dim == 2 else 5)
    nx = cs.nc[0]
    c = cs.slot_cell[a]
    s = ti.Vector.zero(ti.i32, R)          # the runs: first slot, length
    n = ti.Vector.zero(ti.i32, R)
    s[0], n[0] = a + 1, cs.cell_start[c + 2] - (a + 1)
    s[1] = cs.cell_start[c + nx - 1]
    n[1] = cs.cell_start[c + nx + 2] - s[1]
    if ti.static(P.dim == 3):
        layer = nx * cs.nc[1]
        for k in ti.static(range(3)):
            c0 = c + layer + (k - 1) * nx
            s[2 + k] = cs.cell_start[c0 - 1]
            n[2 + k] = cs.cell_start[c0 + 2] - s[2 + k]
    pa, ra = cs.slot_x[a], cs.slot_r[a]
    found = 0
    for t in range(n.sum()):
        b = s[0] + t                        # the t-th slot of the runs, in order
        u = t - n[0]
        for k in ti.static(range(1, R)):
            if u >= 0:
                b = s[k] + u
                u -= n[k]
        d = cs.slot_x[b] - pa
        rr = (ra + cs.slot_r[b]) * grow
        if d.dot(d) < rr * rr:
            i, j = cs.slot_id[a], cs.slot_id[b]
            if joined(rods, i, j) == 0:     # the model's rods, even with the rods effect off
                slot = first + found
                if ti.static(mode == 2):
                    slot = ti.atomic_add(cs.n_pairs[None], 1)
                if ti.static(mode != 0):
                    if slot < cs.pair_capacity:
                        cs.pair_i[slot] = i
                        cs.pair_j[slot] = j
                found += 1
    return found


@ti.func
def find_pairs(P: ti.template(), rods: ti.template(), cs: ti.template()):
    """Candidate pairs in slot order. The serial layout appends them as it goes; the parallel
    ones count per slot, take a prefix sum and write at the offsets (deterministic, and no
    shared counter: with one, Taichi's Vulkan backend lost ~6% of the pairs, measured)."""
    if ti.static(P.fused):
        for a in range(cs.live[None]):
            _scan_slot(P, rods, cs, a, 2, 0)
    else:
        for a in range(cs.live[None]):
            cs.pair_start[a] = _scan_slot(P, rods, cs, a, 0, 0)
        for _ in range(1):  # exclusive prefix sum, serial
            acc = 0
            for a in range(cs.live[None]):
                n = cs.pair_start[a]
                cs.pair_start[a] = acc
                acc += n
            cs.n_pairs[None] = acc
        for a in range(cs.live[None]):
            _scan_slot(P, rods, cs, a, 1, cs.pair_start[a])


@ti.func
def contact_normal(d0, d1, rr):
    """Unit line of centres at the instant of contact (see module docstring)."""
    n = d1
    c = d0.dot(d0) - rr * rr
    delta = d1 - d0
    a = delta.dot(delta)
    if c > 0 and a > 0:
        b = 2 * d0.dot(delta)
        disc = ti.max(b * b - 4 * a * c, 0.0)
        tau = ti.min(ti.max((-b - ti.sqrt(disc)) / (2 * a), 0.0), 1.0)
        n = d0 + tau * delta
    elif c <= 0:
        n = d0
    nn = n.dot(n)
    if nn <= 0:
        n = d1
        nn = n.dot(n)
    return n / ti.sqrt(ti.max(nn, 1e-300))


@ti.func
def rod_energy(P: ti.template(), rods: ti.template(), st: ti.template(), r, xa, xb):
    """Strain energy ½·EA·L0·(ε − εp)² [J] of rod r with its ends at xa, xb (f64, as `measure`)."""
    dx = ti.cast(xb - xa, ti.f64)
    L0 = ti.cast(rods.L0[r], ti.f64)
    el = (ti.sqrt(dx.dot(dx)) - L0) / L0 - ti.cast(st.eps_p[r], ti.f64)
    return 0.5 * ti.cast(rods.EA[material_of(P, rods, r)], ti.f64) * L0 * el * el


@ti.func
def local_energy(P: ti.template(), d: ti.template(), i, xi, vi, half):
    """`local_energy_of` with the kinetic energy at the velocity the step will end with:
    velocity Verlet resolves contacts between its two half kicks, so vi + half·a (half = dt/2;
    a_n stands in for a_{n+1}: under gravity alone they are equal); 0 for the others."""
    return local_energy_of(P, d.pt, d.ctl, d.rods, d.st, i, xi, vi + half * d.st.a[i])


@ti.func
def local_energy_of(P: ti.template(), pt: ti.template(), ctl: ti.template(), rods: ti.template(),
                    st: ti.template(), i, xi, vi):
    """The energy [J] that depends on particle i's position xi and velocity vi (f64): its kinetic
    energy, its gravity potential and the strain energy of its rods (the others at st.x)."""
    m = ti.cast(pt.mass[i], ti.f64)
    v = ti.cast(vi, ti.f64)
    x = ti.cast(xi, ti.f64)
    e = 0.5 * m * v.dot(v)
    if ti.static(P.has_gravity):
        if ti.static(P.static):
            e -= ti.cast(pt.weight[i], ti.f64).dot(x)
        else:
            e -= m * ti.cast(ctl.gravity[None], ti.f64).dot(x)
    if ti.static(P.has_rods):
        for r in range(rods.begin[i], rods.begin[i + 1]):
            e += rod_energy(P, rods, st, r, xi, st.x[rods.j[r]])
        for k in range(rods.end_start[i], rods.end_start[i + 1]):
            r = rods.adj_end[k]
            e += rod_energy(P, rods, st, r, st.x[rods.i[r]], xi)
    return e


@ti.func
def resolve_pair(P: ti.template(), d: ti.template(), st: ti.template(), pt: ti.template(),
                 cs: ti.template(), i, j, clock, half):
    """Resolve one pair; returns 1 (and stamps both particles with `clock`) when it moved
    them: an overlap deeper than 1e-9 of the radii (shallower ones, round-off of an earlier
    correction, are left) or an approach reversed. The energy it removed goes to the ledger."""
    d_ = st.x[j] - st.x[i]
    rr = pt.radius[i] + pt.radius[j]
    dist2 = d_.dot(d_)
    w1, w2 = cs.w[i], cs.w[j]
    acted = 0
    if dist2 < rr * rr and w1 + w2 > 0:
        xi, vi, xj, vj = st.x[i], st.v[i], st.x[j], st.v[j]
        n = contact_normal(st.x_prev[j] - st.x_prev[i], d_, rr)
        dist = ti.sqrt(dist2)
        if rr - dist > 1e-9 * rr:
            u = n
            if dist > 0:
                u = d_ / dist
            corr = (rr - dist) / (w1 + w2)           # eq. 7, split by inverse mass
            st.x[i] -= w1 * corr * u
            st.x[j] += w2 * corr * u
            acted = 1
        vn = (st.v[j] - st.v[i]).dot(n)        # < 0: approaching
        if vn < 0:
            # eqs. 8–9 in inverse-mass form: Δv1 = (1+Cr)·vn·w1/(w1+w2)·n, Δv2 = −(1+Cr)·vn·w2/(w1+w2)·n
            J = (1 + cs.restitution[None]) * vn / (w1 + w2)
            st.v[i] += w1 * J * n
            st.v[j] -= w2 * J * n
            acted = 1
        if acted:
            before = local_energy(P, d, i, xi, vi, half) + local_energy(P, d, j, xj, vj, half)
            after = local_energy(P, d, i, st.x[i], st.v[i], half) + local_energy(P, d, j, st.x[j], st.v[j], half)
            d.led.diss_contacts[0] += before - after
    if acted:
        cs.touched[i] = clock
        cs.touched[j] = clock
    return acted


@ti.func
def _half(P: ti.template(), dt):
    """dt/2 where the contacts run between two half kicks (velocity Verlet), else 0."""
    h = ti.cast(0.0, P.real)
    if ti.static(P.integrator.forces_after_opening or P.integrator.name == "euler"):
        h = ti.cast(0.5 * dt, P.real)
    return h


def _energy_reads(P):
    """What `local_energy` reads: mass, gravity, the rods at the particle and a (Verlet and euler:
    the velocity the step ends with, vi + a·dt/2; a_n under Verlet, carried)."""
    g = ("pt.weight" if P.static else "ctl.gravity") if P.has_gravity else ""
    rods = ("rods.i rods.j rods.L0 rods.EA st.eps_p " + ("rods.mat" if P.shared_materials else "")
            if P.has_rods else "")
    return f"pt.mass st.x st.a rods.begin rods.end_start rods.adj_end {g} {rods}"


def _a_carried(P):
    return "st.a" if P.integrator.forces_after_opening else ""


def _wall_reads(P):
    return "cs.wall_e cs.wall_box cs.wall_ground pt.fixed pt.radius st.x st.v"


GRID = ("cs.bb cs.origin cs.h cs.nc cs.live cs.n_pairs cs.cell_count cs.cell_start cs.cell_of cs.slot_id "
        "cs.slot_cell cs.slot_x cs.slot_r cs.pair_i cs.pair_j")


def _collision_stages(P, opt):
    # the grid's bounding box starts from what the last step reset it to (carried); the sweeps'
    # stamps and clock go on from the last step's
    walls = _wall_reads(P) if P.has_walls else ""
    return [stage("solve_collisions",
                  reads=f"st.x st.x_prev st.v pt.radius cs.idx cs.n cs.h_min cs.max_sweeps cs.w cs.restitution "
                        f"rods.begin rods.end_start rods.adj_end rods.i rods.j led.diss_contacts {walls} "
                        + _energy_reads(P),
                  carried=f"cs.bb cs.touched cs.sweeps_done {_a_carried(P)}",
                  writes=f"st.x st.v led.diss_contacts cs.touched cs.sweeps_done cs.pair_overflow {GRID} "
                         + ("" if P.fused else "cs.pair_start"))]


@declares(_collision_stages)
@ti.func
def collisions_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Broad phase, then serial Gauss–Seidel sweeps over the pairs (and the walls, when present,
    inside each sweep so that a wall never pushes a disc back into a neighbour). After the
    first sweep, a pair (or a wall check) is revisited only when one of its particles moved in
    the previous sweep or this one: otherwise it would see exactly what it saw last time and
    change nothing. The sweeps stop when one changes nothing, or after `max_sweeps`."""
    build_grid(P, d.st, d.pt, d.cs)
    find_pairs(P, d.rods, d.cs)
    half = _half(P, dt)
    for _ in range(1):
        npairs = ti.min(d.cs.n_pairs[None], d.cs.pair_capacity)
        for sweep in range(d.cs.max_sweeps[None]):   # a run-time bound (see engine/core/device.py)
            clock = d.cs.sweeps_done[None] + 1       # stamps: which sweep last moved a particle
            acted = 0
            for p in range(npairs):
                i, j = d.cs.pair_i[p], d.cs.pair_j[p]
                if ti.static(d.cs.revisit_all) or sweep == 0 or d.cs.touched[i] >= clock - 1 \
                        or d.cs.touched[j] >= clock - 1:
                    acted += resolve_pair(P, d, d.st, d.pt, d.cs, i, j, clock, half)
            if ti.static(P.has_walls):
                for k in range(d.cs.n[None]):
                    i = d.cs.idx[k]
                    if ti.static(d.cs.revisit_all) or sweep == 0 or d.cs.touched[i] >= clock - 1:
                        if wall_counted(P, d, i, 0, half):
                            d.cs.touched[i] = clock
                            acted += 1
            d.cs.sweeps_done[None] = clock
            if acted == 0:
                break
        if d.cs.n_pairs[None] > d.cs.pair_capacity:
            d.cs.pair_overflow[None] = 1


@ti.func
def _reflect(x, v, lim, e, sign):
    """Mirror a coordinate that crossed a wall back inside (sign +1: lower wall, −1: upper)."""
    xo, vo = x, v
    if sign * (x - lim) < 0:
        xo = lim + e * (lim - x)
        if sign * v < 0:
            vo = -e * v
    return ti.Vector([xo, vo])


@declares(lambda P, opt: [stage("solve_walls", reads=f"{_wall_reads(P)} led.diss_contacts {_energy_reads(P)}",
                                carried=_a_carried(P), writes="st.x st.v led.diss_contacts")],
          over="ctl.n_particles")
@ti.func
def walls_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Every particle against the walls, in blocks of the ledger (each block's energy summed in
    order: the same bits whatever the threads)."""
    B = ti.static(P.ledger_block)
    n = d.ctl.n_particles[None]
    for b in range((n + B - 1) // B):
        for i in range(b * B, ti.min(n, b * B + B)):
            wall_counted(P, d, i, b, _half(P, dt))


@ti.func
def wall_counted(P: ti.template(), d: ti.template(), i, b, half):
    """`wall_particle`, its energy change added to ledger block b; returns 1 when it acted."""
    xi, vi = d.st.x[i], d.st.v[i]
    crossed = wall_particle(P, d.st, d.pt, d.cs, i)
    if crossed:
        d.led.diss_contacts[b] += local_energy(P, d, i, xi, vi, half) - local_energy(P, d, i, d.st.x[i], d.st.v[i], half)
    return crossed


@ti.func
def wall_particle(P: ti.template(), st: ti.template(), pt: ti.template(), cs: ti.template(), i):
    """Reflect particle i off the ground and the box; returns 1 when it crossed one. The ground
    is a level of the last axis (y in 2D, z in 3D)."""
    e = cs.wall_e[None]
    box = ti.Vector([cs.wall_box[k] for k in ti.static(range(2 * P.dim))])   # lo then hi corner
    r = pt.radius[i]
    crossed = 0
    for c in ti.static(range(P.dim)):
        if not pt.fixed[i][c]:
            xv = ti.Vector([st.x[i][c], st.v[i][c]])
            xv0 = xv
            if ti.static(P.has_box):
                xv = _reflect(xv[0], xv[1], box[c] + r, e, 1)
                xv = _reflect(xv[0], xv[1], box[c + P.dim] - r, e, -1)
            if ti.static(P.has_ground and c == P.dim - 1):
                xv = _reflect(xv[0], xv[1], cs.wall_ground[None] + r, e, 1)
            if xv[0] != xv0[0] or xv[1] != xv0[1]:
                st.x[i][c] = xv[0]
                st.v[i][c] = xv[1]
                crossed = 1
    return crossed
