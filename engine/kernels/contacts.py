"""Particle collisions (paper eqs. 7–9) and straight walls.

Broad phase: a uniform grid rebuilt each step (counting sort of the colliding particles into
cells of size ≥ 2·r_max), so finding contacts costs O(N), not O(N²). Narrow phase: every pair
closer than r_i + r_j that is not joined by a rod. Resolution, in a fixed pair order (Gauss–Seidel):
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
def _cell_coords(sim, p):
    q = (p - sim.grid_origin[None]) / sim.grid_h[None]
    return ti.Vector([ti.max(0, ti.min(ti.cast(ti.floor(q[0]), ti.i32), sim.grid_nx[None] - 1)),
                      ti.max(0, ti.min(ti.cast(ti.floor(q[1]), ti.i32), sim.grid_ny[None] - 1))])


@ti.func
def build_grid(sim):
    nc = sim.n_coll[None]
    big = ti.cast(1e30, sim.real)
    for k in range(nc):
        p = sim.x[sim.coll_idx[k]]
        ti.atomic_min(sim.grid_bb[0], p[0])
        ti.atomic_min(sim.grid_bb[1], p[1])
        ti.atomic_max(sim.grid_bb[2], p[0])
        ti.atomic_max(sim.grid_bb[3], p[1])
    for _ in range(1):
        lo = ti.Vector([sim.grid_bb[0], sim.grid_bb[1]])
        ext = ti.Vector([sim.grid_bb[2], sim.grid_bb[3]]) - lo
        h = ti.max(sim.grid_h_min[None], ti.cast(1e-12, sim.real))
        while (ti.cast(ext[0] / h, ti.i32) + 1) * (ti.cast(ext[1] / h, ti.i32) + 1) > sim.cell_capacity:
            h *= 2
        sim.grid_h[None] = h
        sim.grid_origin[None] = lo
        sim.grid_nx[None] = ti.cast(ext[0] / h, ti.i32) + 1
        sim.grid_ny[None] = ti.cast(ext[1] / h, ti.i32) + 1
        sim.grid_bb[0], sim.grid_bb[1], sim.grid_bb[2], sim.grid_bb[3] = big, big, -big, -big
        sim.n_pairs[None] = 0
    for c in range(sim.grid_nx[None] * sim.grid_ny[None]):
        sim.cell_count[c] = 0
    for k in range(nc):
        cc = _cell_coords(sim, sim.x[sim.coll_idx[k]])
        sim.cell_count[cc[1] * sim.grid_nx[None] + cc[0]] += 1
    for _ in range(1):  # exclusive prefix sum (serial: a single-iteration outer loop)
        acc = 0
        for c in range(sim.grid_nx[None] * sim.grid_ny[None]):
            sim.cell_start[c] = acc
            acc += sim.cell_count[c]
            sim.cell_count[c] = 0
    for k in range(nc):
        cc = _cell_coords(sim, sim.x[sim.coll_idx[k]])
        c = cc[1] * sim.grid_nx[None] + cc[0]
        slot = ti.atomic_add(sim.cell_count[c], 1)
        sim.cell_items[sim.cell_start[c] + slot] = k


@ti.func
def _joined(sim, i, j):
    """True when a rod joins particles i and j (such pairs do not collide)."""
    found = 0
    for k in range(sim.adj_start[i], sim.adj_start[i + 1]):
        code = sim.adj_rod[k]
        r = ti.select(code >= 0, code, ~code)       # forces.adj_entry
        if sim.rod_i[r] + sim.rod_j[r] - i == j:
            found = 1
    return found


@ti.func
def find_pairs(sim):
    for k in range(sim.n_coll[None]):
        i = sim.coll_idx[k]
        cc = _cell_coords(sim, sim.x[i])
        for dy in ti.static(range(-1, 2)):
            for dx in ti.static(range(-1, 2)):
                ux, uy = cc[0] + dx, cc[1] + dy
                if 0 <= ux < sim.grid_nx[None] and 0 <= uy < sim.grid_ny[None]:
                    c = uy * sim.grid_nx[None] + ux
                    for q in range(sim.cell_start[c], sim.cell_start[c] + sim.cell_count[c]):
                        kk = sim.cell_items[q]
                        if kk > k:
                            j = sim.coll_idx[kk]
                            d = sim.x[j] - sim.x[i]
                            # near pairs too (margin): a correction elsewhere may push them together
                            rr = (sim.radius[i] + sim.radius[j]) * (1 + sim.contact_margin)
                            if d.dot(d) < rr * rr and _joined(sim, i, j) == 0:
                                slot = ti.atomic_add(sim.n_pairs[None], 1)
                                if slot < sim.pair_capacity:
                                    sim.pair_i[slot] = i
                                    sim.pair_j[slot] = j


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
def resolve_pair(sim, i, j):
    d = sim.x[j] - sim.x[i]
    rr = sim.radius[i] + sim.radius[j]
    dist2 = d.dot(d)
    w1, w2 = sim.coll_w[i], sim.coll_w[j]
    if dist2 < rr * rr and w1 + w2 > 0:
        n = contact_normal(sim.x_prev[j] - sim.x_prev[i], d, rr)
        dist = ti.sqrt(dist2)
        u = n
        if dist > 0:
            u = d / dist
        corr = (rr - dist) / (w1 + w2)           # eq. 7, split by inverse mass
        sim.x[i] -= w1 * corr * u
        sim.x[j] += w2 * corr * u
        vn = (sim.v[j] - sim.v[i]).dot(n)        # < 0: approaching
        if vn < 0:
            # eqs. 8–9 in inverse-mass form: Δv1 = (1+Cr)·vn·w1/(w1+w2)·n, Δv2 = −(1+Cr)·vn·w2/(w1+w2)·n
            J = (1 + sim.restitution[None]) * vn / (w1 + w2)
            sim.v[i] += w1 * J * n
            sim.v[j] -= w2 * J * n


@ti.func
def solve_collisions(sim):
    """Broad phase, then serial Gauss–Seidel sweeps over the pairs (and the walls, when present,
    inside each sweep so that a wall never pushes a disc back into a neighbour)."""
    build_grid(sim)
    find_pairs(sim)
    for _ in range(1):
        npairs = ti.min(sim.n_pairs[None], sim.pair_capacity)
        for sweep in range(sim.contact_sweeps):
            for p in range(npairs):
                resolve_pair(sim, sim.pair_i[p], sim.pair_j[p])
            if ti.static(sim.has_walls):
                for k in range(sim.n_coll[None]):
                    wall_particle(sim, sim.coll_idx[k])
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
    e = sim.wall_e[None]
    box = sim.wall_box[None]
    if True:
        r = sim.radius[i]
        for c in ti.static(range(2)):
            if not sim.fixed[i][c]:
                xv = ti.Vector([sim.x[i][c], sim.v[i][c]])
                if ti.static(sim.has_box):
                    xv = _reflect(xv[0], xv[1], box[c] + r, e, 1)
                    xv = _reflect(xv[0], xv[1], box[c + 2] - r, e, -1)
                if ti.static(sim.has_ground and c == 1):
                    xv = _reflect(xv[0], xv[1], sim.wall_ground[None] + r, e, 1)
                sim.x[i][c] = xv[0]
                sim.v[i][c] = xv[1]
