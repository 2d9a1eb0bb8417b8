"""Force evaluation: gravity, nodal loads, rods (Hooke, plasticity, damping), supports.

Force buffers: `sim.f` [N] holds external + elastic–plastic rod forces (what the equilibrium
residual measures); `sim.fd` [N] holds the damping forces. The integrators use f + fd.
"""
import taichi as ti


@ti.func
def clear_forces(sim):
    for i in range(sim.n_particles[None]):
        sim.f[i] = ti.Vector([0.0, 0.0], sim.real)
        sim.fd[i] = ti.Vector([0.0, 0.0], sim.real)


@ti.func
def eval_gravity(sim):
    g = sim.gravity[None]
    if ti.static(sim.static):
        g *= ti.cast(sim.load_level[None], sim.real)
    for i in range(sim.n_particles[None]):
        sim.f[i] += sim.mass[i] * g


@ti.func
def load_factor(sim, k, t):
    """Ramp: min(t/T, 1); schedule: piecewise linear in (time, factor), held outside; else 1."""
    fac = ti.cast(1.0, ti.f64)
    if sim.load_ramp[k] > 0:
        fac = ti.min(t / sim.load_ramp[k], 1.0)
    elif sim.load_sched_len[k] > 0:
        s0 = sim.load_sched_start[k]
        n = sim.load_sched_len[k]
        fac = sim.sched_f[s0]
        if t >= sim.sched_t[s0 + n - 1]:
            fac = sim.sched_f[s0 + n - 1]
        elif t > sim.sched_t[s0]:
            for q in range(n - 1):
                ta, tb = sim.sched_t[s0 + q], sim.sched_t[s0 + q + 1]
                if ta <= t < tb:
                    fac = sim.sched_f[s0 + q] + (sim.sched_f[s0 + q + 1] - sim.sched_f[s0 + q]) * (t - ta) / (tb - ta)
    return fac


@ti.func
def eval_loads(sim, t, dt):
    """Nodal loads at time t; external work W += F·v·dt (v as seen by this force evaluation)."""
    for k in range(sim.n_loads[None]):
        node = sim.load_node[k]
        fac = load_factor(sim, k, t)
        if ti.static(sim.static):
            fac *= sim.load_level[None]
        F = sim.load_force[k] * ti.cast(fac, sim.real)
        sim.f[node] += F
        sim.work_loads[None] += ti.cast(F.dot(sim.v[node]), ti.f64) * dt


@ti.func
def rod_elastic_force(sim, r, eps, write: ti.template()):
    """Paper eqs. 2–5: F = EA(ε − εp); the elastic range is [−εc, εt] around εp, and εp follows ε
    when the elastic strain leaves it (elastic–perfectly plastic, loading and unloading)."""
    ea = sim.rod_EA[r]
    el = eps - sim.eps_p[r]
    if ti.static(sim.has_plasticity):
        et = sim.rod_fy_t[r] / ea
        ec = sim.rod_fy_c[r] / ea
        new_p = sim.eps_p[r]
        if el > et:
            new_p = eps - et
        elif el < -ec:
            new_p = eps + ec
        if ti.static(write):
            # plastic work: the yield force times the plastic elongation
            dp = new_p - sim.eps_p[r]
            fy = ti.select(dp > 0, sim.rod_fy_t[r], sim.rod_fy_c[r])
            if dp != 0:
                sim.diss_plastic[None] += ti.cast(fy * ti.abs(dp) * sim.rod_L0[r], ti.f64)
            sim.eps_p[r] = new_p
        el = eps - new_p
    return ea * el


@ti.func
def rod_damping_force(sim, r, i, j, e, dt):
    """Paper eq. 6: F_d = −C · (relative axial velocity); returned as the force on node j along e."""
    vrel = (sim.v[j] - sim.v[i]).dot(e)
    sim.diss_damping[None] += ti.cast(sim.rod_C[r] * vrel * vrel, ti.f64) * dt
    return -sim.rod_C[r] * vrel


@ti.func
def eval_rod_forces(sim, dt, write: ti.template()):
    """Axial force of every rod; scattered onto its end particles (atomic add) or, on the gather
    path, stored per rod for `gather_rod_forces`."""
    for r in range(sim.n_rods[None]):
        i, j = sim.rod_i[r], sim.rod_j[r]
        d = sim.x[j] - sim.x[i]
        length = ti.sqrt(d.dot(d))
        e = d / length
        eps = (length - sim.rod_L0[r]) / sim.rod_L0[r]
        F = rod_elastic_force(sim, r, eps, write)
        sim.rod_force[r] = F
        Fd = ti.cast(0.0, sim.real)
        if ti.static(sim.has_damping):
            Fd = rod_damping_force(sim, r, i, j, e, dt)
        if ti.static(sim.gather):
            sim.rod_e[r] = e
            sim.rod_fd[r] = -Fd
        else:
            # tension (F > 0) pulls i towards j (+e) and j towards i
            sim.f[i] += F * e
            sim.f[j] -= F * e
            if ti.static(sim.has_damping):
                sim.fd[i] -= Fd * e
                sim.fd[j] += Fd * e


@ti.func
def gather_rod_forces(sim):
    """Deterministic per-particle sum over a fixed CSR adjacency (fixed summation order)."""
    for i in range(sim.n_particles[None]):
        acc = ti.Vector([0.0, 0.0], sim.real)
        accd = ti.Vector([0.0, 0.0], sim.real)
        for k in range(sim.adj_start[i], sim.adj_start[i + 1]):
            r = sim.adj_rod[k]
            s = sim.adj_sign[k]
            acc += s * sim.rod_force[r] * sim.rod_e[r]
            if ti.static(sim.has_damping):
                accd += s * sim.rod_fd[r] * sim.rod_e[r]
        sim.f[i] += acc
        if ti.static(sim.has_damping):
            sim.fd[i] += accd


@ti.func
def apply_supports(sim, write: ti.template()):
    """Restrained components: zero acceleration and velocity; reaction = −(net force). Free
    components: a = F/m. Tracks the equilibrium residual max|f| over free components."""
    for i in range(sim.n_particles[None]):
        ftot = sim.f[i] + sim.fd[i]
        for c in ti.static(range(2)):
            if sim.fixed[i][c]:
                sim.reaction[i][c] = -ftot[c]
                if ti.static(write):
                    sim.a[i][c] = 0.0
                    sim.v[i][c] = 0.0
            else:
                sim.reaction[i][c] = 0.0
                if ti.static(write):
                    sim.a[i][c] = ftot[c] * sim.inv_mass[i]
                if ti.static(sim.track_residual):
                    ti.atomic_max(sim.residual[None], ti.cast(ti.abs(sim.f[i][c]), ti.f64))
