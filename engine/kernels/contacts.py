"""Particle collisions (paper eqs. 7–9) and straight walls.

Broad phase: a uniform grid rebuilt each step (counting sort of the colliding particles into
cells of size ≥ 2·r_max·(1 + margin), their positions and radii copied in cell order), so finding
contacts costs O(N), not O(N²): each cell is paired with itself and four neighbours (a half
stencil: every pair of cells once), reading contiguous data. Narrow phase: every pair closer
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
"""
import taichi as ti


@ti.func
def _cell_of(sim, p):
    """Cell index of a point; the grid has one empty cell of padding on every side, so the
    neighbours of an occupied cell always exist."""
    q = (p - sim.grid_origin[None]) / sim.grid_h[None]
    nx, ny = sim.grid_nx[None], sim.grid_ny[None]
    cx = ti.max(1, ti.min(ti.cast(ti.floor(q[0]), ti.i32), nx - 2))
    cy = ti.max(1, ti.min(ti.cast(ti.floor(q[1]), ti.i32), ny - 2))
    return cy * nx + cx


BLOCK = 4096   # particles per bounding-box block (one atomic per block, not per particle)


@ti.func
def build_grid(sim):
    """Counting sort of the colliding particles into cells: cell_start[c] .. cell_start[c + 1]
    are cell c's slots; slot q holds particle cs_id[q] with its position, radius and cell."""
    nc = sim.n_coll[None]
    big = ti.cast(1e30, sim.real)
    for b in range((nc + BLOCK - 1) // BLOCK):
        lo = ti.Vector([big, big])
        hi = -lo
        for k in range(b * BLOCK, ti.min(nc, (b + 1) * BLOCK)):
            p = sim.x[sim.coll_idx[k]]
            lo = ti.min(lo, p)
            hi = ti.max(hi, p)
        ti.atomic_min(sim.grid_bb[0], lo[0])
        ti.atomic_min(sim.grid_bb[1], lo[1])
        ti.atomic_max(sim.grid_bb[2], hi[0])
        ti.atomic_max(sim.grid_bb[3], hi[1])
    for _ in range(1):
        lo = ti.Vector([sim.grid_bb[0], sim.grid_bb[1]])
        ext = ti.Vector([sim.grid_bb[2], sim.grid_bb[3]]) - lo
        h = ti.max(sim.grid_h_min[None], ti.cast(1e-12, sim.real))
        while (ti.cast(ext[0] / h, ti.i32) + 3) * (ti.cast(ext[1] / h, ti.i32) + 3) >= sim.cell_capacity:
            h *= 2
        sim.grid_h[None] = h
        sim.grid_origin[None] = lo - h
        sim.grid_nx[None] = ti.cast(ext[0] / h, ti.i32) + 3
        sim.grid_ny[None] = ti.cast(ext[1] / h, ti.i32) + 3
        sim.grid_bb[0], sim.grid_bb[1], sim.grid_bb[2], sim.grid_bb[3] = big, big, -big, -big
        sim.n_pairs[None] = 0
    ncell = sim.grid_nx[None] * sim.grid_ny[None]
    for c in range(ncell):
        sim.cell_count[c] = 0
    for k in range(nc):
        c = _cell_of(sim, sim.x[sim.coll_idx[k]])
        sim.coll_cell[k] = c
        sim.cell_count[c] += 1
    for _ in range(1):  # exclusive prefix sum (serial: a single-iteration outer loop)
        acc = 0
        for c in range(ncell):
            sim.cell_start[c] = acc
            acc += sim.cell_count[c]
            sim.cell_count[c] = 0
        sim.cell_start[ncell] = acc
    for k in range(nc):
        i = sim.coll_idx[k]
        c = sim.coll_cell[k]
        q = sim.cell_start[c] + ti.atomic_add(sim.cell_count[c], 1)
        sim.cs_id[q] = i
        sim.cs_cell[q] = c
        sim.cs_x[q] = sim.x[i]
        sim.cs_r[q] = sim.radius[i]
    if ti.static(not sim.fused):
        # in parallel the slots within a cell come in thread order: sort each cell (a few
        # items) by particle index, so the pair and sweep order is reproducible run to run
        for c in range(ncell):
            s0 = sim.cell_start[c]
            for a in range(s0 + 1, sim.cell_start[c + 1]):
                q = a
                while q > s0 and sim.cs_id[q - 1] > sim.cs_id[q]:
                    _swap_slots(sim, q - 1, q)
                    q -= 1


@ti.func
def _swap_slots(sim, p, q):
    sim.cs_id[p], sim.cs_id[q] = sim.cs_id[q], sim.cs_id[p]
    sim.cs_x[p], sim.cs_x[q] = sim.cs_x[q], sim.cs_x[p]
    sim.cs_r[p], sim.cs_r[q] = sim.cs_r[q], sim.cs_r[p]     # same cell: cs_cell stays


@ti.func
def _joined(sim, i, j):
    """True when a rod joins particles i and j (such pairs do not collide)."""
    found = 0
    for r in range(sim.rod_begin[i], sim.rod_begin[i + 1]):
        if sim.rod_j[r] == j:
            found = 1
    for k in range(sim.end_start[i], sim.end_start[i + 1]):
        if sim.rod_i[sim.adj_end[k]] == j:
            found = 1
    return found


@ti.func
def _scan_slot(sim, a, mode: ti.template(), first):
    """The candidates of slot a: the later particles of its own cell and its east neighbour,
    and the three cells of the row above (a half stencil: every pair of cells once; in cell
    order both are one contiguous run of slots). mode 0 counts them; mode 1 writes them from
    pair slot `first` on; mode 2 takes pair slots from the global counter (serial layout)."""
    grow = 1 + sim.contact_margin  # near pairs too: a correction elsewhere may push them together
    nx = sim.grid_nx[None]
    c = sim.cs_cell[a]
    s1, n1 = a + 1, sim.cell_start[c + 2] - (a + 1)
    s2, n2 = sim.cell_start[c + nx - 1], sim.cell_start[c + nx + 2] - sim.cell_start[c + nx - 1]
    pa, ra = sim.cs_x[a], sim.cs_r[a]
    found = 0
    for t in range(n1 + n2):
        b = s1 + t
        if t >= n1:
            b = s2 + (t - n1)
        d = sim.cs_x[b] - pa
        rr = (ra + sim.cs_r[b]) * grow
        if d.dot(d) < rr * rr:
            i, j = sim.cs_id[a], sim.cs_id[b]
            if _joined(sim, i, j) == 0:     # the model's rods, even with the rods effect off
                slot = first + found
                if ti.static(mode == 2):
                    slot = ti.atomic_add(sim.n_pairs[None], 1)
                if ti.static(mode != 0):
                    if slot < sim.pair_capacity:
                        sim.pair_i[slot] = i
                        sim.pair_j[slot] = j
                found += 1
    return found


@ti.func
def find_pairs(sim):
    """Candidate pairs in slot order. The serial layout appends them as it goes; the parallel
    ones count per slot, take a prefix sum and write at the offsets (deterministic, and no
    shared counter: with one, Taichi's Vulkan backend lost ~6% of the pairs, measured)."""
    if ti.static(sim.fused):
        for a in range(sim.n_coll[None]):
            _scan_slot(sim, a, 2, 0)
    else:
        for a in range(sim.n_coll[None]):
            sim.pair_start[a] = _scan_slot(sim, a, 0, 0)
        for _ in range(1):  # exclusive prefix sum, serial
            acc = 0
            for a in range(sim.n_coll[None]):
                n = sim.pair_start[a]
                sim.pair_start[a] = acc
                acc += n
            sim.n_pairs[None] = acc
        for a in range(sim.n_coll[None]):
            _scan_slot(sim, a, 1, sim.pair_start[a])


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
def resolve_pair(sim, i, j, clock):
    """Resolve one pair; returns 1 (and stamps both particles with `clock`) when it moved
    them: an overlap deeper than 1e-9 of the radii (shallower ones, round-off of an earlier
    correction, are left) or an approach reversed."""
    d = sim.x[j] - sim.x[i]
    rr = sim.radius[i] + sim.radius[j]
    dist2 = d.dot(d)
    w1, w2 = sim.coll_w[i], sim.coll_w[j]
    acted = 0
    if dist2 < rr * rr and w1 + w2 > 0:
        n = contact_normal(sim.x_prev[j] - sim.x_prev[i], d, rr)
        dist = ti.sqrt(dist2)
        if rr - dist > 1e-9 * rr:
            u = n
            if dist > 0:
                u = d / dist
            corr = (rr - dist) / (w1 + w2)           # eq. 7, split by inverse mass
            sim.x[i] -= w1 * corr * u
            sim.x[j] += w2 * corr * u
            acted = 1
        vn = (sim.v[j] - sim.v[i]).dot(n)        # < 0: approaching
        if vn < 0:
            # eqs. 8–9 in inverse-mass form: Δv1 = (1+Cr)·vn·w1/(w1+w2)·n, Δv2 = −(1+Cr)·vn·w2/(w1+w2)·n
            J = (1 + sim.restitution[None]) * vn / (w1 + w2)
            sim.v[i] += w1 * J * n
            sim.v[j] -= w2 * J * n
            acted = 1
    if acted:
        sim.touched[i] = clock
        sim.touched[j] = clock
    return acted


@ti.func
def solve_collisions(sim):
    """Broad phase, then serial Gauss–Seidel sweeps over the pairs (and the walls, when present,
    inside each sweep so that a wall never pushes a disc back into a neighbour). After the
    first sweep, a pair (or a wall check) is revisited only when one of its particles moved in
    the previous sweep or this one: otherwise it would see exactly what it saw last time and
    change nothing. The sweeps stop when one changes nothing, or after `contact_sweeps`."""
    build_grid(sim)
    find_pairs(sim)
    for _ in range(1):
        npairs = ti.min(sim.n_pairs[None], sim.pair_capacity)
        for sweep in range(sim.max_sweeps[None]):   # a run-time bound (see Simulation)
            clock = sim.sweeps_done[None] + 1       # stamps: which sweep last moved a particle
            acted = 0
            for p in range(npairs):
                i, j = sim.pair_i[p], sim.pair_j[p]
                if ti.static(sim.revisit_all) or sweep == 0 or sim.touched[i] >= clock - 1 \
                        or sim.touched[j] >= clock - 1:
                    acted += resolve_pair(sim, i, j, clock)
            if ti.static(sim.has_walls):
                for k in range(sim.n_coll[None]):
                    i = sim.coll_idx[k]
                    if ti.static(sim.revisit_all) or sweep == 0 or sim.touched[i] >= clock - 1:
                        if wall_particle(sim, i):
                            sim.touched[i] = clock
                            acted += 1
            sim.sweeps_done[None] = clock
            if acted == 0:
                break
        if sim.n_pairs[None] > sim.pair_capacity:
            sim.pair_overflow[None] = 1


@ti.func
def _reflect(x, v, lim, e, sign):
    """Mirror a coordinate that crossed a wall back inside (sign +1: lower wall, −1: upper)."""
    xo, vo = x, v
    if sign * (x - lim) < 0:
        xo = lim + e * (lim - x)
        if sign * v < 0:
            vo = -e * v
    return ti.Vector([xo, vo])


@ti.func
def solve_walls(sim):
    for i in range(sim.n_particles[None]):
        wall_particle(sim, i)


@ti.func
def wall_particle(sim, i):
    """Reflect particle i off the ground and the box; returns 1 when it crossed one."""
    e = sim.wall_e[None]
    box = sim.wall_box[None]
    r = sim.radius[i]
    crossed = 0
    for c in ti.static(range(2)):
        if not sim.fixed[i][c]:
            xv = ti.Vector([sim.x[i][c], sim.v[i][c]])
            xv0 = xv
            if ti.static(sim.has_box):
                xv = _reflect(xv[0], xv[1], box[c] + r, e, 1)
                xv = _reflect(xv[0], xv[1], box[c + 2] - r, e, -1)
            if ti.static(sim.has_ground and c == 1):
                xv = _reflect(xv[0], xv[1], sim.wall_ground[None] + r, e, 1)
            if xv[0] != xv0[0] or xv[1] != xv0[1]:
                sim.x[i][c] = xv[0]
                sim.v[i][c] = xv[1]
                crossed = 1
    return crossed
