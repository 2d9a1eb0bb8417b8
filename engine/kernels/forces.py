"""Force evaluation: gravity, nodal loads, rods (Hooke, plasticity, damping), supports.

Force buffers: `sim.f` [N] holds external + elastic–plastic rod forces (what the equilibrium
residual measures); `sim.fd` [N] holds the damping forces. The integrators use f + fd.

The gather layout's step is two parallel passes without atomics (`eval_rods_store`, then
`gather_particles`): every rod once, storing its end force, then every particle summing its
rods' stored forces over a fixed adjacency, with the supports and the kick in the same pass.
Rods are held sorted by their first node, so the rods a particle begins are one contiguous run
(`rod_begin`); the rods it ends are listed in `adj_end` (CSR, `end_start`). Its refresh (and steps that track the equilibrium residual, which needs the damping part
apart) use `eval_particle_forces_gather`, which evaluates each rod from both ends.
"""
import taichi as ti


def uses_fd(sim, write):
    """(Compile time.) Whether the damping forces go to their own buffer fd: for a refresh
    (reported apart) and for the equilibrium residual (it measures f without them); a plain
    step adds them to f."""
    return sim.has_damping and (not write or sim.track_residual)


@ti.func
def body_force(sim, i):
    """Gravity on particle i [N] (call under `ti.static(sim.has_gravity)`): m·g; in static mode
    the weight from the PHYSICAL mass (`sim.weight`; the relaxation's masses are fictitious)
    times the load factor."""
    if ti.static(sim.static):
        return sim.weight[i] * ti.cast(sim.load_level[None], sim.real)
    else:
        return sim.mass[i] * sim.gravity[None]


@ti.func
def init_particle_forces(sim, i, write: ti.template()):
    """The start of a force evaluation for particle i: f = m·g (or 0), fd = 0."""
    g = ti.Vector([0.0, 0.0], sim.real)
    if ti.static(sim.has_gravity):
        g = body_force(sim, i)
    sim.f[i] = g
    if ti.static(uses_fd(sim, write)):
        sim.fd[i] = ti.Vector([0.0, 0.0], sim.real)


@ti.func
def init_forces(sim, write: ti.template()):
    for i in range(sim.n_particles[None]):
        init_particle_forces(sim, i, write)


@ti.func
def load_factor(sim, k, t):
    """Ramp: min(t/T, 1); schedule: piecewise linear in (time, factor), held outside; else 1."""
    return scaling(sim, sim.load_ramp[k], sim.load_sched_start[k], sim.load_sched_len[k], t)


@ti.func
def scaling(sim, ramp, s0, n, t):
    """The factor of a load with ramp time `ramp` [s] (0: none) or the schedule rows s0 .. s0+n−1
    (n = 0: none) at time t."""
    fac = ti.cast(1.0, ti.f64)
    if ramp > 0:
        fac = ti.min(t / ramp, 1.0)
    elif n > 0:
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
def load_at(sim, k, t, dt):
    """Load k at time t; external work W += F·v·dt (v as seen by this force evaluation)."""
    fac = load_factor(sim, k, t)
    if ti.static(sim.static):
        fac *= sim.load_level[None]
    F = sim.load_force[k] * ti.cast(fac, sim.real)
    sim.work_loads[None] += ti.cast(F.dot(sim.v[sim.load_node[k]]), ti.f64) * dt
    return F


@ti.func
def moving_load_at(sim, m, t, dt, buf: ti.template()):
    """Moving load m at time t (SPEC §2), added into buf: at distance s = speed·(t − start)
    along its path, on the segment a → b a fraction w of the way, a carries (1 − w)·P and b
    carries w·P (a simply supported stringer); nothing before the start or beyond the path's
    end. A point on an interior particle belongs to the segment ending there (as
    `model.path_share`). External work W += (P_a·v_a + P_b·v_b)·dt."""
    s = sim.move_speed[m] * (t - sim.move_start[m])
    p0 = sim.move_path_start[m]
    n = sim.move_path_len[m]
    if s >= 0.0 and s <= sim.path_s[p0 + n - 1]:
        q = 0
        for k in range(1, n - 1):
            if s > sim.path_s[p0 + k]:
                q = k
        w = (s - sim.path_s[p0 + q]) / (sim.path_s[p0 + q + 1] - sim.path_s[p0 + q])
        fac = scaling(sim, sim.move_ramp[m], sim.move_sched_start[m], sim.move_sched_len[m], t)
        if ti.static(sim.static):
            fac *= sim.load_level[None]
        P = sim.move_force[m] * ti.cast(fac, sim.real)
        Pa = P * ti.cast(1.0 - w, sim.real)
        Pb = P * ti.cast(w, sim.real)
        a, b = sim.path_node[p0 + q], sim.path_node[p0 + q + 1]
        buf[a] += Pa
        buf[b] += Pb
        sim.work_loads[None] += ti.cast(Pa.dot(sim.v[a]) + Pb.dot(sim.v[b]), ti.f64) * dt


@ti.func
def eval_loads(sim, t, dt):
    """Nodal loads at time t, added to f: the fixed ones, then the moving ones, in one loop,
    serially (loads on one node, and the work ledger, add in a fixed order: bit-reproducible on
    the parallel layouts too)."""
    ti.loop_config(serialize=True)
    for k in range(sim.n_loads[None] + sim.n_moving[None]):
        if k < sim.n_loads[None]:
            sim.f[sim.load_node[k]] += load_at(sim, k, t, dt)
        else:
            moving_load_at(sim, k - sim.n_loads[None], t, dt, sim.f)


@ti.func
def eval_loads_ext(sim, t, dt):
    """Gather layout: the nodal loads into the per-particle buffer fext, serially (loads on the
    same node add in a fixed order: bit-reproducible)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        for k in range(sim.n_loads[None]):
            sim.fext[sim.load_node[k]] = ti.Vector([0.0, 0.0], sim.real)
        for k in range(sim.n_path[None]):
            sim.fext[sim.path_node[k]] = ti.Vector([0.0, 0.0], sim.real)
        for k in range(sim.n_loads[None]):
            sim.fext[sim.load_node[k]] += load_at(sim, k, t, dt)
        for m in range(sim.n_moving[None]):
            moving_load_at(sim, m, t, dt, sim.fext)


@ti.func
def rod_elastic_force(sim, r, eps, write: ti.template(), owner):
    """Paper eqs. 2–5: F = EA(ε − εp); the elastic range is [−εc, εt] around εp, and εp follows ε
    when the elastic strain leaves it (elastic–perfectly plastic, loading and unloading).
    εt = Fy_t/EA and εc = Fy_c/EA are precomputed per rod. Only the `owner` evaluation (one per
    rod per step) writes the plastic strain; the return map is idempotent, so an evaluation that
    sees the updated εp computes the same force. Returns [F, plastic work of this update] (the
    caller adds the work to its block's ledger: `ledger_blocks`)."""
    el = eps - sim.eps_p[r]
    wp = ti.cast(0.0, ti.f64)
    if ti.static(sim.has_plasticity):
        new_p = sim.eps_p[r]
        if el > sim.rod_eps_t[r]:
            new_p = eps - sim.rod_eps_t[r]
        elif el < -sim.rod_eps_c[r]:
            new_p = eps + sim.rod_eps_c[r]
        if ti.static(write):
            dp = new_p - sim.eps_p[r]
            if owner and dp != 0:
                # plastic work: the yield force (EA·ε-range) times the plastic elongation
                fy = sim.rod_EA[r] * ti.select(dp > 0, sim.rod_eps_t[r], sim.rod_eps_c[r])
                wp = ti.cast(fy * ti.abs(dp) * sim.rod_L0[r], ti.f64)
                sim.eps_p[r] = new_p
        el = eps - new_p
    return ti.Vector([ti.cast(sim.rod_EA[r] * el, ti.f64), wp])


@ti.func
def rod_axial(sim, r, dt, write: ti.template(), owner):
    """One rod: [F, F_d, e_x, e_y, P_d, W_p] with F = EA(ε − εp) (tension positive), F_d the eq. 6
    damping force C·(relative axial velocity), e the unit vector from its first to its second
    node, P_d the damping power and W_p the plastic work of the owner evaluation (0 for the other
    end). The caller sums P_d·dt and W_p per block of its loop (`ledger_blocks`): a fixed order,
    so the ledgers are bit-reproducible (a float atomic add from many threads is not)."""
    i, j = sim.rod_i[r], sim.rod_j[r]
    d = sim.x[j] - sim.x[i]
    length = ti.sqrt(d.dot(d))
    e = d * (1.0 / length)
    eps = (length - sim.rod_L0[r]) * sim.rod_inv_L0[r]
    Fw = rod_elastic_force(sim, r, eps, write, owner)
    F = ti.cast(Fw[0], sim.real)
    Fd = ti.cast(0.0, sim.real)
    power = ti.cast(0.0, sim.real)
    if ti.static(sim.has_damping):
        vrel = (sim.v[j] - sim.v[i]).dot(e)
        Fd = sim.rod_C[r] * vrel
        if owner:
            power = Fd * vrel
    if ti.static(not write):        # a step does not store it: Simulation.derived asks for it
        if owner:
            sim.rod_force[r] = F
    return ti.Vector([F, Fd, e[0], e[1], power, ti.cast(Fw[1], sim.real)])


@ti.func
def scatter_rod(sim, r, dt, write: ti.template()):
    """One rod's forces added to its end particles; returns [damping power, plastic work]."""
    q = rod_axial(sim, r, dt, write, True)
    i, j = sim.rod_i[r], sim.rod_j[r]
    e = ti.Vector([q[2], q[3]])
    if ti.static(uses_fd(sim, write)):
        sim.f[i] += q[0] * e
        sim.f[j] -= q[0] * e
        sim.fd[i] += q[1] * e
        sim.fd[j] -= q[1] * e
    else:
        F = (q[0] + q[1]) * e
        sim.f[i] += F
        sim.f[j] -= F
    return ti.Vector([q[4], q[5]])


@ti.func
def add_to_ledgers(sim, b, power, work_p, dt):
    """Block b's damping power and plastic work of one step into its ledger slots."""
    if ti.static(sim.has_damping):
        sim.diss_damping[b] += power * dt
    if ti.static(sim.has_plasticity):
        sim.diss_plastic[b] += work_p


@ti.func
def eval_rod_forces(sim, dt, write: ti.template()):
    """Scatter layouts: every rod once, its force added to both end particles (atomic adds in
    the parallel layout, plain adds in the serial fused one). Tension (F > 0) pulls the first
    node along +e and the second along −e; damping opposes the relative axial velocity. The
    rods run in fixed blocks (`ledger_blocks`; one block in the fused layout), each summing its
    damping power and plastic work in registers."""
    B = ti.static(sim.ledger_block)
    nr = sim.n_rods[None]
    for b in range((nr + B - 1) // B):
        acc = ti.Vector([0.0, 0.0], ti.f64)
        for r in range(b * B, ti.min(b * B + B, nr)):
            acc += ti.cast(scatter_rod(sim, r, dt, write), ti.f64)
        add_to_ledgers(sim, b, acc[0], acc[1], dt)


@ti.func
def eval_rods_store(sim, dt):
    """Gather layout, pass 1 of 2: every rod once, in parallel (by blocks), no atomics: its force
    on its first node, (F + F_d)·e, into rod_fvec (the second node gets the opposite)."""
    B = ti.static(sim.ledger_block)
    nr = sim.n_rods[None]
    for b in range((nr + B - 1) // B):
        acc = ti.Vector([0.0, 0.0], ti.f64)
        for r in range(b * B, ti.min(b * B + B, nr)):
            q = rod_axial(sim, r, dt, True, True)
            sim.rod_fvec[r] = (q[0] + q[1]) * ti.Vector([q[2], q[3]])
            acc += ti.cast(ti.Vector([q[4], q[5]]), ti.f64)
        add_to_ledgers(sim, b, acc[0], acc[1], dt)


@ti.func
def gather_particles(sim, dt, kick: ti.template(), drift_next, integrate: ti.template()):
    """Gather layout, pass 2 of 2: each particle sums gravity, its loads (fext) and its rods'
    stored forces in a fixed order, then as `apply_supports` (a = F/m; restrained components
    get a = v = 0 and the reaction) and, with `kick`, velocity Verlet's closing half kick. With
    `drift_next` ≠ 0 it also takes the next step's opening kick and drift (v += a·dt/2,
    x += v·dt): the same operations in the same order as the separate pass, so the result is
    bit-identical; the caller allows it only where nothing runs between the two (no contacts,
    no kinetic damping, no equilibrium check). With `integrate` (taylor2, euler) the
    integrator's update of this particle follows in the same pass (it reads only the particle's
    own x, v, a; the rods read x in the next step's first pass)."""
    for i in range(sim.n_particles[None]):
        ftot = ti.Vector([0.0, 0.0], sim.real)
        if ti.static(sim.has_gravity):
            ftot = body_force(sim, i)
        if ti.static(sim.has_loads):
            ftot += sim.fext[i]
        if ti.static(sim.has_rods):
            for r in range(sim.rod_begin[i], sim.rod_begin[i + 1]):    # the rods i begins: +
                ftot += sim.rod_fvec[r]
            for k in range(sim.end_start[i], sim.end_start[i + 1]):    # the rods i ends: −
                ftot -= sim.rod_fvec[sim.adj_end[k]]
        a = ti.Vector([0.0, 0.0], sim.real)
        v = sim.v[i]
        for c in ti.static(range(2)):
            if sim.fixed[i][c]:
                sim.reaction[i][c] = -ftot[c]   # free components keep the 0 of upload_model
                v[c] = 0.0
            else:
                a[c] = ftot[c] * sim.inv_mass[i]
        sim.a[i] = a
        if ti.static(kick):
            v += 0.5 * dt * a
            if drift_next:
                v += 0.5 * dt * a
                sim.x[i] += dt * v
        sim.v[i] = v
        if ti.static(integrate):
            sim.integ.particle(sim, i, dt)


@ti.func
def eval_particle_forces_gather(sim, dt, write: ti.template()):
    """Gather layout, one fused pass: each particle sums gravity and its rods' forces over the
    fixed adjacency (each rod is evaluated from both ends, bit-identically; the first end owns
    its state). Assigns f and fd: no separate clear or scatter, no atomics,
    deterministic summation order."""
    B = ti.static(sim.ledger_block)
    n = sim.n_particles[None]
    for b in range((n + B - 1) // B):
        led = ti.Vector([0.0, 0.0], ti.f64)
        for i in range(b * B, ti.min(b * B + B, n)):
            acc = ti.Vector([0.0, 0.0], sim.real)
            accd = ti.Vector([0.0, 0.0], sim.real)
            if ti.static(sim.has_gravity):
                acc = body_force(sim, i)
            if ti.static(sim.has_rods):
                for r in range(sim.rod_begin[i], sim.rod_begin[i + 1]):    # i begins r: owns its state
                    q = rod_axial(sim, r, dt, write, True)
                    e = ti.Vector([q[2], q[3]])
                    acc += q[0] * e
                    accd += q[1] * e
                    led += ti.cast(ti.Vector([q[4], q[5]]), ti.f64)
                for k in range(sim.end_start[i], sim.end_start[i + 1]):
                    q = rod_axial(sim, sim.adj_end[k], dt, write, False)
                    e = ti.Vector([q[2], q[3]])
                    acc -= q[0] * e
                    accd -= q[1] * e
            sim.f[i] = acc
            sim.fd[i] = accd
        add_to_ledgers(sim, b, led[0], led[1], dt)


@ti.func
def apply_supports(sim, dt, write: ti.template(), kick: ti.template(), integrate: ti.template()):
    """Restrained components: zero acceleration and velocity; reaction = −(net force). Free
    components: a = F/m. Tracks the equilibrium residual max|f| over free components. With
    `kick` (velocity Verlet, a step), the closing half kick v += a·dt/2 in the same loop; with
    `integrate` (taylor2, euler, a step) the integrator's update of the particle."""
    for i in range(sim.n_particles[None]):
        ftot = sim.f[i]
        if ti.static(uses_fd(sim, write)):
            ftot += sim.fd[i]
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
        if ti.static(write and kick):
            sim.v[i] += 0.5 * dt * sim.a[i]
        if ti.static(integrate):
            sim.integ.particle(sim, i, dt)
