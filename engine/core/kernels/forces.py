"""Force evaluation: gravity, nodal loads, rods (Hooke, plasticity, damping), supports.

dt is the step in f64 (the ledgers and the loads' work use it so); the integrator gets it in the
plan's precision. Per-element functions take the plan P and the field groups they read and write (engine/core/device.py),
so each is callable on its own; the loop functions at the end (`*_loop`) are the stages the step
is built from (engine/core/stages.py), each one parallel loop over particles or rods.

Force buffers: `out.f` holds external + elastic–plastic rod forces (what the equilibrium residual
measures); `out.fd` holds the damping forces when they are kept apart (`P.damping_apart`).

How rod forces reach the particles (`P.rods_by`):
  scatter    every rod once, its force added to both end particles (plain adds in the serial
             fused layout, atomic adds in the parallel `atomic` one);
  store      two parallel passes without atomics: every rod once, storing its end force
             (`rods_store_loop`), then every particle summing its rods' stored forces over a fixed
             adjacency with the supports and the integrator's closing in the same pass (`gather_loop`);
  both_ends  one pass: each particle evaluates its rods from both ends, bit-identically, the first
             end owning the rod's state (`both_ends_loop`; refreshes, and steps that track the
             equilibrium residual, which needs the damping part apart).
Rods are held sorted by their first node, so the rods a particle begins are one contiguous run
(`rods.begin`); the rods it ends are listed in `rods.adj_end` (CSR, `rods.end_start`).

Each loop function declares, just above it (`@declares`, engine/core/access.py), the stages it
runs and the fields each reads and writes; the `*_stage(s)` functions below hold the declarations
that several loops share.
"""
import taichi as ti

from engine.core.access import declares, stage


def zero(P):
    return ti.Vector.zero(P.real, P.dim)


# -- gravity --------------------------------------------------------------------------------
@ti.func
def body_force(P: ti.template(), pt: ti.template(), ctl: ti.template(), i):
    """Gravity on particle i [N] (call under `ti.static(P.has_gravity)`): m·g; in static mode
    the weight from the PHYSICAL mass (`pt.weight`; the relaxation's masses are fictitious)
    times the load factor."""
    if ti.static(P.static):
        return pt.weight[i] * ti.cast(ctl.load_level[None], P.real)
    else:
        return pt.mass[i] * ctl.gravity[None]


@ti.func
def start_forces(P: ti.template(), pt: ti.template(), ctl: ti.template(), out: ti.template(), i,
                 write: ti.template()):
    """The start of a force evaluation for particle i: f = m·g (or 0), fd = 0."""
    g = ti.Vector.zero(P.real, P.dim)
    if ti.static(P.has_gravity):
        g = body_force(P, pt, ctl, i)
    out.f[i] = g
    if ti.static(P.damping_apart(write)):
        out.fd[i] = ti.Vector.zero(P.real, P.dim)


# -- loads ----------------------------------------------------------------------------------
@ti.func
def scaling(ld: ti.template(), ramp, s0, n, t):
    """The factor of a load with ramp time `ramp` [s] (0: none) or the schedule rows s0 .. s0+n−1
    (n = 0: none) at time t: min(t/T, 1), or piecewise linear in (time, factor), held outside."""
    fac = ti.cast(1.0, ti.f64)
    if ramp > 0:
        fac = ti.min(t / ramp, 1.0)
    elif n > 0:
        fac = ld.sched_f[s0]
        if t >= ld.sched_t[s0 + n - 1]:
            fac = ld.sched_f[s0 + n - 1]
        elif t > ld.sched_t[s0]:
            for q in range(n - 1):
                ta, tb = ld.sched_t[s0 + q], ld.sched_t[s0 + q + 1]
                if ta <= t < tb:
                    fac = ld.sched_f[s0 + q] + (ld.sched_f[s0 + q + 1] - ld.sched_f[s0 + q]) * (t - ta) / (tb - ta)
    return fac


@ti.func
def work_of(P: ti.template(), st: ti.template(), ld: ti.template(), F, node, s, on_path: ti.template(), dt):
    """The work [J] of the force F on particle `node` over the step: F·v·dt (v as this force
    evaluation sees it) in f64; in f32 F·Δx, Δx the particle's displacement since the last force
    evaluation (ld.x_eval[s] for a nodal load, ld.path_x_eval[s] on a path; then set to x). In
    f32 a velocity that round-off has frozen (x + v·dt rounds to x) kept adding F·v·dt while
    nothing moved, and a resting run's supplied energy drifted until the divergence check called
    it diverged (hyperstatic square, f32, dt = 0.1 × the limit: "diverged" at t = 7.1 s). In exact
    arithmetic the two agree for velocity Verlet; for taylor2 and euler Δx counts a step's motion
    at the next evaluation."""
    w = ti.cast(0.0, ti.f64)
    if ti.static(P.precision == "f32"):
        x = st.x[node]
        if ti.static(on_path):
            w = _displacement_work(F, x, ld.path_x_eval, s)
        else:
            w = _displacement_work(F, x, ld.x_eval, s)
    else:
        w = ti.cast(F.dot(st.v[node]), ti.f64) * dt
    return w


@ti.func
def _displacement_work(F, x, x_eval: ti.template(), s):
    w = ti.cast(F, ti.f64).dot(ti.cast(x, ti.f64) - ti.cast(x_eval[s], ti.f64))
    x_eval[s] = x
    return w


@ti.func
def load_at(P: ti.template(), ld: ti.template(), ctl: ti.template(), st: ti.template(),
            led: ti.template(), k, t, dt):
    """Load k at time t; external work W += `work_of` it."""
    fac = scaling(ld, ld.ramp[k], ld.sched_start[k], ld.sched_len[k], t)
    if ti.static(P.static):
        fac *= ctl.load_level[None]
    F = ld.force[k] * ti.cast(fac, P.real)
    led.work_loads[None] += work_of(P, st, ld, F, ld.node[k], k, False, dt)
    return F


@ti.func
def moving_load_into(P: ti.template(), ld: ti.template(), ctl: ti.template(), st: ti.template(),
                     led: ti.template(), m, t, dt, buf: ti.template()):
    """Moving load m at time t (docs/scene-format.md), added into buf: at distance s = speed·(t − start)
    along its path, on the segment a → b a fraction w of the way, a carries (1 − w)·P and b
    carries w·P (a simply supported stringer); nothing before the start or beyond the path's
    end. A point on an interior particle belongs to the segment ending there (as
    `model.path_share`). External work W += (P_a·v_a + P_b·v_b)·dt (f32: by displacement, see
    `work_of`)."""
    s = ld.move_speed[m] * (t - ld.move_start[m])
    p0 = ld.move_path_start[m]
    n = ld.move_path_len[m]
    if s >= 0.0 and s <= ld.path_s[p0 + n - 1]:
        q = 0
        for k in range(1, n - 1):
            if s > ld.path_s[p0 + k]:
                q = k
        w = (s - ld.path_s[p0 + q]) / (ld.path_s[p0 + q + 1] - ld.path_s[p0 + q])
        fac = scaling(ld, ld.move_ramp[m], ld.move_sched_start[m], ld.move_sched_len[m], t)
        if ti.static(P.static):
            fac *= ctl.load_level[None]
        F = ld.move_force[m] * ti.cast(fac, P.real)
        Pa = F * ti.cast(1.0 - w, P.real)
        Pb = F * ti.cast(w, P.real)
        a, b = ld.path_node[p0 + q], ld.path_node[p0 + q + 1]
        buf[a] += Pa
        buf[b] += Pb
        if ti.static(P.precision == "f32"):
            led.work_loads[None] += work_of(P, st, ld, Pa, a, p0 + q, True, dt) + \
                work_of(P, st, ld, Pb, b, p0 + q + 1, True, dt)
        else:
            led.work_loads[None] += ti.cast(Pa.dot(st.v[a]) + Pb.dot(st.v[b]), ti.f64) * dt
    if ti.static(P.precision == "f32"):     # every point of the path follows its particle
        for k in range(n):
            ld.path_x_eval[p0 + k] = st.x[ld.path_node[p0 + k]]


# -- rods -----------------------------------------------------------------------------------
@ti.func
def material_of(P: ti.template(), rods: ti.template(), r):
    """The row of rod r in the material table (εt, εc, EA, C): the rod's own row on the serial
    layout, a shared row (`rods.mat[r]`) on the parallel ones (P.shared_materials)."""
    m = r
    if ti.static(P.shared_materials):
        m = rods.mat[r]
    return m


@ti.func
def return_map(P: ti.template(), rods: ti.template(), st: ti.template(), r, m, eps,
               write: ti.template(), owner):
    """Paper eqs. 2–5: F = EA(ε − εp); the elastic range is [−εc, εt] around εp, and εp follows ε
    when the elastic strain leaves it (elastic–perfectly plastic, loading and unloading).
    εt = Fy_t/EA and εc = Fy_c/EA are precomputed (material row m). Only the `owner` evaluation (one per
    rod per step) writes the plastic strain; the return map is idempotent, so an evaluation that
    sees the updated εp computes the same force. Returns [F, plastic work of this update]."""
    el = eps - st.eps_p[r]
    wp = ti.cast(0.0, ti.f64)
    if ti.static(P.has_plasticity):
        new_p = st.eps_p[r]
        if el > rods.eps_t[m]:
            new_p = eps - rods.eps_t[m]
        elif el < -rods.eps_c[m]:
            new_p = eps + rods.eps_c[m]
        if ti.static(write):
            dp = new_p - st.eps_p[r]
            if owner and dp != 0:
                # plastic work: the yield force (EA·ε-range) times the plastic elongation
                fy = rods.EA[m] * ti.select(dp > 0, rods.eps_t[m], rods.eps_c[m])
                wp = ti.cast(fy * ti.abs(dp) * rods.L0[r], ti.f64)
                st.eps_p[r] = new_p
        el = eps - new_p
    if ti.static(P.has_cables):
        el = cable_strain(rods, m, el)
    return ti.Vector([ti.cast(rods.EA[m] * el, ti.f64), wp])


@ti.func
def cable_strain(rods: ti.template(), m, el):
    """A cable (tension only, material row m) carries EA·el while taut (el > 0) and nothing while
    slack: its elastic strain counts as 0 then (call under `ti.static(P.has_cables)`)."""
    out = el
    if rods.tension_only[m] != 0 and el < 0:
        out = 0.0
    return out


@ti.func
def rod_damping(P: ti.template(), rods: ti.template(), st: ti.template(), m, i, j, e, owner):
    """Eq. 6: F_d = C·(relative axial velocity) (C of material row m), and its power F_d·v_rel
    (owner evaluation only)."""
    vrel = (st.v[j] - st.v[i]).dot(e)
    Fd = rods.C[m] * vrel
    power = ti.cast(0.0, P.real)
    if owner:
        power = Fd * vrel
    return ti.Vector([Fd, power])


@ti.func
def rod_axial(P: ti.template(), rods: ti.template(), st: ti.template(), out: ti.template(), r,
              write: ti.template(), owner):
    """One rod: [F, F_d, e (P.dim components), P_d, W_p] with F = EA(ε − εp) (tension positive),
    F_d the damping force, e the unit vector from its first to its second node, P_d the damping
    power and W_p the plastic work of the owner evaluation (0 for the other end). The caller sums
    P_d·dt and W_p per block of its loop (`add_to_ledgers`): a fixed order, so the ledgers are
    bit-reproducible (a float atomic add from many threads is not). A refresh (not `write`)
    stores F in `out.rod_force`; a step does not (Simulation.derived asks for it)."""
    i, j = rods.i[r], rods.j[r]
    d = st.x[j] - st.x[i]
    length = ti.sqrt(d.dot(d))
    e = d * (1.0 / length)
    eps = (length - rods.L0[r]) * rods.inv_L0[r]
    m = material_of(P, rods, r)
    Fw = return_map(P, rods, st, r, m, eps, write, owner)
    F = ti.cast(Fw[0], P.real)
    dmp = ti.Vector([0.0, 0.0], P.real)
    if ti.static(P.has_damping):
        dmp = rod_damping(P, rods, st, m, i, j, e, owner)
        if ti.static(P.has_cables):
            if rods.tension_only[m] != 0 and F <= 0:    # a slack cable damps nothing either
                dmp = ti.Vector([0.0, 0.0], P.real)
    if ti.static(not write):
        if owner:
            out.rod_force[r] = F
    q = ti.Vector.zero(P.real, P.dim + 4)
    q[0], q[1] = F, dmp[0]
    for c in ti.static(range(P.dim)):
        q[2 + c] = e[c]
    q[P.dim + 2], q[P.dim + 3] = dmp[1], ti.cast(Fw[1], P.real)
    return q


@ti.func
def axis(P: ti.template(), q):
    """The unit vector e out of a rod_axial record."""
    e = ti.Vector.zero(P.real, P.dim)
    for c in ti.static(range(P.dim)):
        e[c] = q[2 + c]
    return e


@ti.func
def ledger_terms(P: ti.template(), q):
    """[damping power, plastic work] of a rod_axial record, as f64."""
    return ti.cast(ti.Vector([q[P.dim + 2], q[P.dim + 3]]), ti.f64)


@ti.func
def add_to_ledgers(P: ti.template(), led: ti.template(), b, acc, dt):
    """Block b's damping power and plastic work of one step into its ledger slots."""
    if ti.static(P.has_damping):
        led.diss_damping[b] += acc[0] * dt
    if ti.static(P.has_plasticity):
        led.diss_plastic[b] += acc[1]


@ti.func
def scatter_rod(P: ti.template(), rods: ti.template(), st: ti.template(), out: ti.template(), r,
                write: ti.template()):
    """One rod's forces added to its end particles; returns [damping power, plastic work]. Tension
    (F > 0) pulls the first node along +e and the second along −e; damping opposes the relative
    axial velocity."""
    q = rod_axial(P, rods, st, out, r, write, True)
    i, j = rods.i[r], rods.j[r]
    e = axis(P, q)
    if ti.static(P.damping_apart(write)):
        out.f[i] += q[0] * e
        out.f[j] -= q[0] * e
        out.fd[i] += q[1] * e
        out.fd[j] -= q[1] * e
    else:
        F = (q[0] + q[1]) * e
        out.f[i] += F
        out.f[j] -= F
    return ledger_terms(P, q)


# -- supports -------------------------------------------------------------------------------
@ti.func
def support_particle(P: ti.template(), pt: ti.template(), st: ti.template(), out: ti.template(), i,
                     ftot, write: ti.template()):
    """Particle i under the net force ftot: restrained components get zero acceleration and
    velocity and the reaction −(net force); free ones a = F/m (their reaction stays the 0 of
    upload_model)."""
    a, v = supported(P, pt, st, out, i, ftot)
    if ti.static(write):
        st.a[i] = a
        st.v[i] = v


@ti.func
def supported(P: ti.template(), pt: ti.template(), st: ti.template(), out: ti.template(), i, ftot):
    """`support_particle` on values in registers: writes the reactions, returns (a, v)."""
    a = ti.Vector.zero(P.real, P.dim)
    v = st.v[i]
    for c in ti.static(range(P.dim)):
        if pt.fixed[i][c]:
            out.reaction[i][c] = -ftot[c]
            v[c] = 0.0
        else:
            a[c] = ftot[c] * pt.inv_mass[i]
    return a, v


# -- the declarations shared by several loops (engine/core/access.py) --------------------------
def gravity_stage(P):
    """m·g (static mode: the physical weight × the load factor) into the loop's force sum."""
    return stage("eval_gravity", reads="pt.weight ctl.load_level" if P.static else "pt.mass ctl.gravity")


def clear_stage(P, write):
    return stage("clear_forces", writes="out.f out.fd" if P.damping_apart(write) else "out.f")


def rod_stages(P, head, write, into, adds):
    """The rod law as stages: `head` (Hooke, F = EA(ε − εp), into the field `into`, which it adds to
    when `adds`), then plasticity and damping when the plan has them. `into` = "out.rod_fvec"
    (the two-pass gather) takes the damping force too; otherwise it goes to fd when kept apart."""
    mat = "rods.mat" if P.shared_materials else ""
    cables = "rods.tension_only" if P.has_cables else ""
    refresh = "out.rod_force" if not write else ""
    out = [stage(head, reads=f"rods.i rods.j rods.L0 rods.inv_L0 rods.EA st.x st.eps_p {mat} {cables} "
                             + (into if adds else ""),
                 writes=f"{into} {refresh}")]
    if P.has_plasticity:
        out.append(stage("plasticity", reads=f"rods.eps_t rods.eps_c rods.EA rods.L0 st.eps_p {mat} led.diss_plastic",
                         writes="led.diss_plastic " + ("st.eps_p" if write else "")))
    if P.has_damping:
        fd = "out.fd" if into != "out.rod_fvec" and P.damping_apart(write) else into
        out.append(stage("eval_rod_damping", reads=f"st.v rods.C {mat} {cables} led.diss_damping "
                                                   + (fd if adds else ""),
                         writes=f"led.diss_damping {fd}"))
    return out


def supports_stage(P, write, reads):
    """Supports on the net force (`reads`: where it comes from): reactions of the restrained
    components (the free ones keep theirs: read, carried), a = F/m and v = 0 where restrained."""
    return stage("apply_supports", reads=f"pt.fixed pt.inv_mass st.v {reads}", carried="out.reaction",
                 writes="out.reaction " + ("st.a st.v" if write else ""))


def loads_reads(P):
    """The fields a load evaluation reads (fixed and moving loads, schedules, the work ledger)."""
    f32 = "st.x loads.x_eval loads.path_x_eval" if P.precision == "f32" else "st.v"
    return (f"ctl.n_loads ctl.n_moving loads.node loads.force loads.ramp loads.sched_start loads.sched_len "
            f"loads.sched_t loads.sched_f loads.move_force loads.move_speed loads.move_start loads.move_ramp "
            f"loads.move_sched_start loads.move_sched_len loads.move_path_start loads.move_path_len "
            f"loads.path_node loads.path_s led.work_loads {f32} " + ("ctl.load_level" if P.static else ""))


def loads_writes(P):
    return "led.work_loads " + ("loads.x_eval loads.path_x_eval" if P.precision == "f32" else "")


# -- the stages: loops over particles or rods (engine/core/stages.py composes them) ----------------
@declares(lambda P, opt: [clear_stage(P, opt.write)] + ([gravity_stage(P)] if P.has_gravity else []),
          over="ctl.n_particles")
@ti.func
def clear_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """f = m·g (or 0), fd = 0 for every particle (scatter layouts)."""
    for i in range(d.ctl.n_particles[None]):
        start_forces(P, d.pt, d.ctl, d.out, i, opt.write)


@declares(lambda P, opt: [stage("eval_loads", reads=loads_reads(P) + " out.f", writes="out.f " + loads_writes(P))])
@ti.func
def loads_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Nodal loads at time t, added to f: the fixed ones, then the moving ones, in one loop,
    serially (loads on one node, and the work ledger, add in a fixed order: bit-reproducible on
    the parallel layouts too)."""
    ti.loop_config(serialize=True)
    for k in range(d.ctl.n_loads[None] + d.ctl.n_moving[None]):
        if k < d.ctl.n_loads[None]:
            d.out.f[d.loads.node[k]] += load_at(P, d.loads, d.ctl, d.st, d.led, k, t, dt)
        else:
            moving_load_into(P, d.loads, d.ctl, d.st, d.led, k - d.ctl.n_loads[None], t, dt, d.out.f)


# fext is zeroed at the loaded particles only; the others keep the 0 of the upload (carried)
@declares(lambda P, opt: [stage("eval_loads_ext", reads=loads_reads(P) + " ctl.n_path", carried="out.fext",
                                writes="out.fext " + loads_writes(P))])
@ti.func
def loads_ext_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Two-pass gather: the nodal loads into the per-particle buffer fext, serially (loads on the
    same node add in a fixed order: bit-reproducible)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        loads_into_fext(P, d, t, dt)


@ti.func
def loads_into_fext(P: ti.template(), d: ti.template(), t, dt):
    """The body of `loads_ext_loop` (serial; the team launch calls it on one worker)."""
    for k in range(d.ctl.n_loads[None]):
        d.out.fext[d.loads.node[k]] = ti.Vector.zero(P.real, P.dim)
    for k in range(d.ctl.n_path[None]):
        d.out.fext[d.loads.path_node[k]] = ti.Vector.zero(P.real, P.dim)
    for k in range(d.ctl.n_loads[None]):
        d.out.fext[d.loads.node[k]] += load_at(P, d.loads, d.ctl, d.st, d.led, k, t, dt)
    for m in range(d.ctl.n_moving[None]):
        moving_load_into(P, d.loads, d.ctl, d.st, d.led, m, t, dt, d.out.fext)


@declares(lambda P, opt: rod_stages(P, "eval_rod_forces", opt.write, "out.f", adds=True), over="ctl.n_rods")
@ti.func
def scatter_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Scatter layouts: every rod once, in fixed blocks (one block in the fused layout), each
    summing its damping power and plastic work in registers."""
    B = ti.static(P.ledger_block)
    nr = d.ctl.n_rods[None]
    for b in range((nr + B - 1) // B):
        acc = ti.Vector([0.0, 0.0], ti.f64)
        for r in range(b * B, ti.min(b * B + B, nr)):
            acc += scatter_rod(P, d.rods, d.st, d.out, r, opt.write)
        add_to_ledgers(P, d.led, b, acc, dt)


@declares(lambda P, opt: rod_stages(P, "eval_rods_store", True, "out.rod_fvec", adds=False), over="ctl.n_rods")
@ti.func
def rods_store_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Two-pass gather, pass 1: every rod once, in parallel (by blocks), no atomics: its force on
    its first node, (F + F_d)·e, into rod_fvec (the second node gets the opposite)."""
    B = ti.static(P.ledger_block)
    for b in range((d.ctl.n_rods[None] + B - 1) // B):
        rods_store_block(P, d, b, dt)


@ti.func
def rods_store_block(P: ti.template(), d: ti.template(), b, dt):
    """Ledger block b of `rods_store_loop`: its rods' end forces into rod_fvec, its damping power
    and plastic work into its ledger slots."""
    B = ti.static(P.ledger_block)
    acc = ti.Vector([0.0, 0.0], ti.f64)
    for r in range(b * B, ti.min(b * B + B, d.ctl.n_rods[None])):
        q = rod_axial(P, d.rods, d.st, d.out, r, True, True)
        d.out.rod_fvec[r] = (q[0] + q[1]) * axis(P, q)
        acc += ledger_terms(P, q)
    add_to_ledgers(P, d.led, b, acc, dt)


def _gather_stages(P, opt):
    gather = stage("gather_particles", reads=("out.fext " if P.has_loads else "")
                   + ("out.rod_fvec rods.begin rods.end_start rods.adj_end" if P.has_rods else ""))
    out = [gather] + ([gravity_stage(P)] if P.has_gravity else []) + [supports_stage(P, True, "")]
    if opt.closing:
        out.append(P.integrator.closing_stage(P))
    if opt.merge:       # the next step's opening, on this step's a (in registers): not carried
        s = P.integrator.opening_stage(P)
        out.append(s._replace(name=s.name + "_next", carried=frozenset()))
    return out


@declares(_gather_stages, over="ctl.n_particles")
@ti.func
def gather_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Two-pass gather, pass 2: each particle sums gravity, its loads (fext) and its rods' stored
    forces in a fixed order, then the supports and (in a step) the integrator's closing.
    `drift_next` ≠ 0: another step of this advance() follows — the pass then also takes its
    opening (`P.merge_opening`) and leaves a unstored (`P.a_per_block`)."""
    for i in range(d.ctl.n_particles[None]):
        gather_particle(P, d, i, dt, drift_next, opt)


@ti.func
def gather_particle(P: ti.template(), d: ti.template(), i, dt, drift_next, opt: ti.template()):
    """Particle i of `gather_loop`."""
    ftot = ti.Vector.zero(P.real, P.dim)
    if ti.static(P.has_gravity):
        ftot = body_force(P, d.pt, d.ctl, i)
    if ti.static(P.has_loads):
        ftot += d.out.fext[i]
    if ti.static(P.has_rods):
        for r in range(d.rods.begin[i], d.rods.begin[i + 1]):    # the rods i begins: +
            ftot += d.out.rod_fvec[r]
        for k in range(d.rods.end_start[i], d.rods.end_start[i + 1]):    # the rods i ends: −
            ftot -= d.out.rod_fvec[d.rods.adj_end[k]]
    a, v = supported(P, d.pt, d.st, d.out, i, ftot)
    if ti.static(opt.merge or (opt.closing and not P.integrator.forces_after_opening)):   # P.a_per_block
        if not drift_next:
            d.st.a[i] = a     # a block's last step stores a; the others keep it in registers
    else:
        d.st.a[i] = a
    if ti.static(opt.closing):
        # the integrator's closing (and, merged, the next step's opening) in registers; the
        # same operations as its field form (`closing`), so the same bits
        dtr = ti.cast(dt, P.real)
        if ti.static(P.integrator.closing_moves_x):
            x = d.st.x[i]
            if ti.static(P.has_collisions):
                d.st.x_prev[i] = x
            x, v = P.integrator.close(x, v, a, dtr)
            d.st.x[i] = x
        else:
            _, v = P.integrator.close(v, v, a, dtr)
            if ti.static(opt.merge):
                if drift_next:
                    x, v = P.integrator.open(d.st.x[i], v, a, dtr)
                    d.st.x[i] = x
    d.st.v[i] = v


def _both_ends_stages(P, opt):
    rods = P.has_rods
    head = stage("gather_forces_both_ends", reads="rods.begin rods.end_start rods.adj_end" if rods else "",
                 writes="out.f out.fd")
    out = [head] + ([gravity_stage(P)] if P.has_gravity else [])
    if rods:
        law = rod_stages(P, "rod_law", opt.write, "out.f", adds=False)   # the law's reads, under head's name
        out[0] = head._replace(reads=head.reads | law[0].reads, writes=head.writes | law[0].writes)
        out += law[1:]
    return out


@declares(_both_ends_stages, over="ctl.n_particles")
@ti.func
def both_ends_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """One-pass gather: each particle sums gravity and its rods' forces over the fixed adjacency
    (each rod evaluated from both ends; the first end owns its state). Assigns f and fd: no
    separate clear or scatter, no atomics, a fixed summation order."""
    B = ti.static(P.ledger_block)
    n = d.ctl.n_particles[None]
    for b in range((n + B - 1) // B):
        led = ti.Vector([0.0, 0.0], ti.f64)
        for i in range(b * B, ti.min(b * B + B, n)):
            acc = ti.Vector.zero(P.real, P.dim)
            accd = ti.Vector.zero(P.real, P.dim)
            if ti.static(P.has_gravity):
                acc = body_force(P, d.pt, d.ctl, i)
            if ti.static(P.has_rods):
                for r in range(d.rods.begin[i], d.rods.begin[i + 1]):    # i begins r: owns its state
                    q = rod_axial(P, d.rods, d.st, d.out, r, opt.write, True)
                    e = axis(P, q)
                    acc += q[0] * e
                    accd += q[1] * e
                    led += ledger_terms(P, q)
                for k in range(d.rods.end_start[i], d.rods.end_start[i + 1]):
                    q = rod_axial(P, d.rods, d.st, d.out, d.rods.adj_end[k], opt.write, False)
                    e = axis(P, q)
                    acc -= q[0] * e
                    accd -= q[1] * e
            d.out.f[i] = acc
            d.out.fd[i] = accd
        add_to_ledgers(P, d.led, b, led, dt)


def _supports_stages(P, opt):
    net = "out.f " + ("out.fd" if P.damping_apart(opt.write) else "")
    s = supports_stage(P, opt.write, net)
    if P.track_residual:        # max |f| over the free components, from 0 each evaluation
        s = s._replace(writes=s.writes | {"ctl.residual"})
    return [s] + ([P.integrator.closing_stage(P)] if opt.closing else [])


@declares(_supports_stages, over="ctl.n_particles")
@ti.func
def supports_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Every particle: the supports on f (+ fd), the equilibrium residual max|f| over free
    components (when tracked), and in a step the integrator's closing."""
    if ti.static(P.track_residual):
        d.ctl.residual[None] = 0.0
    for i in range(d.ctl.n_particles[None]):
        ftot = d.out.f[i]
        if ti.static(P.damping_apart(opt.write)):
            ftot += d.out.fd[i]
        support_particle(P, d.pt, d.st, d.out, i, ftot, opt.write)
        if ti.static(P.track_residual):
            for c in ti.static(range(P.dim)):
                if not d.pt.fixed[i][c]:
                    ti.atomic_max(d.ctl.residual[None], ti.cast(ti.abs(d.out.f[i][c]), ti.f64))
        if ti.static(opt.closing):
            P.integrator.closing(P, d.st, i, ti.cast(dt, P.real))
