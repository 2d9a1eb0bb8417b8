"""Frames in the engine: particle rotations and co-rotational Euler–Bernoulli beams (see
docs/frames.md).

Each particle that a beam end is rigidly joined to has a rotation θ (from its initial
orientation) and an angular velocity ω, integrated by the scene's integrator exactly as x and v
(the integrator's register forms `open`/`close`). A beam's chord turns by ψ (the angle from its
initial direction to the current one, exact at any size); its ends turn relative to the chord by
β = θ − ψ (wrapped to (−π, π]). With k = EI/L0 the end moments are

    M_a = k(4e_a + 2e_b),  M_b = k(2e_a + 4e_b),   e = β − βp (the plastic end rotation)

(a released end: M = 0 there and the other end's 3k·e), plus the bending dashpot, the same law
with k → C·L0²/12 on the rates β̇ (engine/model/beams.py states the rule). The node exerts M on the beam, so the
beam turns each end particle by −M; the shear (M_a + M_b)/L across the current chord pushes the
first particle along −n and the second along +n (n = e rotated by +90°): the forces that balance
the moments, and −∂U/∂x of the bending energy. `plastic_moment` caps |M| at Mp (elastic–
perfectly plastic on e, loading and unloading, the rods' return map applied to the 2×2 law).

Two stages, in the scatter (fused) layout: `beams_loop` before the supports (moments, shear,
moment loads; Verlet's opening of θ), `turn_loop` after them (rotational supports and reaction
moments, the equilibrium residual of the moments, the closing of θ).
"""
import math

import numpy as np
import taichi as ti

from engine.core.access import declares, stage
from engine.core.kernels import forces


class BeamFields:
    """The frame's fields (N particles, R rods of the simulation's capacity), in their own SNode
    trees: rotation state, rotational inertia and supports, beam constants, end moments."""

    def __init__(self, P, caps):
        real = P.real
        N, R, L = caps["particles"], caps["rods"], caps["loads"]
        pending = []

        def S(dtype, n, k=0):
            f = ti.Vector.field(k, dtype) if k else ti.field(dtype)
            pending.append((n, f, dtype in (ti.f64, ti.i64)))
            return f

        self.n_beams = S(ti.i32, ())
        self.theta, self.omega, self.alpha = S(real, N), S(real, N), S(real, N)   # [rad], [rad/s], [rad/s²]
        self.torque = S(real, N)          # net moment on the particle [N m] (this evaluation)
        self.inv_J = S(real, N)           # 1/J [1/(kg m²)], 0 where the particle does not turn
        self.J = S(real, N)               # rotational inertia [kg m²]
        self.turn = S(ti.i32, N)          # 1: the particle turns (a rigid beam end), 0: not
        self.rz = S(ti.i32, N)            # 1: rotation restrained
        self.inv_len = S(real, N)         # 1 / the longest beam at the particle [1/m] (residual)
        self.reaction_m = S(real, N)      # reaction moment of an rz support [N m]
        self.load_moment = S(real, L)     # each load's moment [N m]
        self.beam = S(ti.i32, R)          # the beams' rod indices (engine order), n_beams of them
        self.k = S(real, R)               # EI/L0 [N m]
        self.rel = S(ti.i32, R)           # released ends: bit 1 start, bit 2 end
        self.Mp = S(real, R)              # plastic moment [N m], inf = elastic
        self.c = S(real, R)               # bending dashpot C·L0²/12 [N m s] (engine/model/beams.py)
        self.e0 = S(real, R, 2)           # initial chord direction (unit)
        self.beta_p = S(real, R, 2)       # plastic end rotations [rad]
        self.M = S(real, R, 2)            # end moments (refresh) [N m], counter-clockwise on the beam
        self.work = S(ti.f64, ())         # work of the moment loads [J]
        self.diss_damping = S(ti.f64, ())  # bending damping dissipation [J]
        self.diss_plastic = S(ti.f64, ())  # plastic hinge dissipation [J]
        self.energy = S(ti.f64, 2)        # measure: rotational kinetic, bending strain [J]
        self._trees = []
        for wide in (True, False):
            fb = ti.FieldsBuilder()
            for n, f, w in pending:
                if w == wide:
                    (fb.place(f) if n == () else fb.dense(ti.i, n).place(f))
            if any(w == wide for _, _, w in pending):
                self._trees.append(fb.finalize())


# -- one beam ---------------------------------------------------------------------------------
@ti.func
def wrap(a):
    """An angle to (−π, π]."""
    return ti.atan2(ti.sin(a), ti.cos(a))


@ti.func
def end_moments(k, rel, ea, eb):
    """Elastic end moments from the elastic end rotations (e_a, e_b), releases condensed."""
    Ma, Mb = 0.0 * k, 0.0 * k
    if rel == 0:
        Ma, Mb = k * (4.0 * ea + 2.0 * eb), k * (2.0 * ea + 4.0 * eb)
    elif rel == 2:
        Ma = 3.0 * k * ea
    elif rel == 1:
        Mb = 3.0 * k * eb
    return Ma, Mb


@ti.func
def plastic_return(k, rel, Mp, Ma, Mb, eb, ea):
    """The return map: trial moments (Ma, Mb) capped at ±Mp, the other end following the law
    with its own elastic rotation held (a hinge at a: M_b = M_a/2 + 3k·e_b). Returns the final
    moments and which ends yielded."""
    ya, yb = 0, 0
    if ti.abs(Ma) > Mp and ti.abs(Mb) > Mp:
        Ma, Mb = ti.math.sign(Ma) * Mp, ti.math.sign(Mb) * Mp
        ya, yb = 1, 1
    elif ti.abs(Ma) > Mp:
        Ma = ti.math.sign(Ma) * Mp
        ya = 1
        if rel == 0:
            Mb = 0.5 * Ma + 3.0 * k * eb
            if ti.abs(Mb) > Mp:
                Mb = ti.math.sign(Mb) * Mp
                yb = 1
    elif ti.abs(Mb) > Mp:
        Mb = ti.math.sign(Mb) * Mp
        yb = 1
        if rel == 0:
            Ma = 0.5 * Mb + 3.0 * k * ea
            if ti.abs(Ma) > Mp:
                Ma = ti.math.sign(Ma) * Mp
                ya = 1
    return Ma, Mb, ya, yb


@ti.func
def elastic_rotations(k, rel, Ma, Mb):
    """The inverse law: (e_a, e_b) that give (Ma, Mb) (a released end's is not defined: 0)."""
    ea, eb = 0.0 * k, 0.0 * k
    if rel == 0:
        ea, eb = (2.0 * Ma - Mb) / (6.0 * k), (2.0 * Mb - Ma) / (6.0 * k)
    elif rel == 2:
        ea = Ma / (3.0 * k)
    elif rel == 1:
        eb = Mb / (3.0 * k)
    return ea, eb


@ti.func
def eval_beam(P: ti.template(), d: ti.template(), r, write: ti.template()):
    """Beam r (engine rod index): adds its shear to f (its damping part to fd when kept apart)
    and its end moments to the end particles' torques; updates βp in a step; returns
    [damping power, plastic work of this update]."""
    i, j = d.rods.i[r], d.rods.j[r]
    dx = d.st.x[j] - d.st.x[i]
    L = ti.sqrt(dx.dot(dx))
    e = dx / L
    n = ti.Vector([-e[1], e[0]])
    e0 = d.bm.e0[r]
    psi = ti.atan2(e0[0] * e[1] - e0[1] * e[0], e0[0] * e[0] + e0[1] * e[1])   # chord rotation
    ba, bb = wrap(d.bm.theta[i] - psi), wrap(d.bm.theta[j] - psi)
    k, rel = d.bm.k[r], d.bm.rel[r]
    bp = d.bm.beta_p[r]
    Ma, Mb = end_moments(k, rel, ba - bp[0], bb - bp[1])
    wp = ti.cast(0.0, ti.f64)
    if ti.static(P.has_plasticity):
        Mp = d.bm.Mp[r]
        ya, yb = 0, 0
        Ma, Mb, ya, yb = plastic_return(k, rel, Mp, Ma, Mb, bb - bp[1], ba - bp[0])
        if ya + yb > 0:
            ea, eb = elastic_rotations(k, rel, Ma, Mb)
            new = bp
            if ya:
                new[0] = ba - ea
            if yb:
                new[1] = bb - eb
            if ti.static(write):
                wp = ti.cast(ti.abs(Ma * (new[0] - bp[0])) + ti.abs(Mb * (new[1] - bp[1])), ti.f64)
                d.bm.beta_p[r] = new
    if ti.static(not write):
        d.bm.M[r] = ti.Vector([Ma, Mb])
    V = (Ma + Mb) / L
    d.out.f[i] -= V * n
    d.out.f[j] += V * n
    d.bm.torque[i] -= Ma
    d.bm.torque[j] -= Mb
    power = ti.cast(0.0, ti.f64)
    if ti.static(P.has_damping):
        psi_dot = n.dot(d.st.v[j] - d.st.v[i]) / L
        da, db = d.bm.omega[i] - psi_dot, d.bm.omega[j] - psi_dot
        Mda, Mdb = end_moments(d.bm.c[r], rel, da, db)
        Vd = (Mda + Mdb) / L
        if ti.static(P.damping_apart(write)):
            d.out.fd[i] -= Vd * n
            d.out.fd[j] += Vd * n
        else:
            d.out.f[i] -= Vd * n
            d.out.f[j] += Vd * n
        d.bm.torque[i] -= Mda
        d.bm.torque[j] -= Mdb
        power = ti.cast(Mda * da + Mdb * db, ti.f64)
    return ti.Vector([power, wp])


# -- the stages -------------------------------------------------------------------------------
def _beams_stages(P, opt):
    """eval_beams (moments and shear; in a Verlet step first the opening of θ on α_n, carried),
    then the return map on the end rotations, the bending dashpot and the moment loads."""
    write = opt.write
    opening = opt.closing and P.integrator.forces_after_opening
    fd = "out.fd" if P.has_damping and P.damping_apart(write) else ""
    out = [stage("eval_beams",
                 reads=f"bm.n_beams bm.beam bm.turn rods.i rods.j st.x bm.e0 bm.theta bm.k bm.rel bm.beta_p out.f "
                       + ("bm.omega" if opening else ""),
                 carried="bm.alpha" if opening else "",
                 writes="out.f bm.torque " + ("bm.theta bm.omega" if opening else "") + ("" if write else " bm.M"))]
    if P.has_plasticity:
        out.append(stage("plasticity", reads="bm.Mp bm.beta_p bm.diss_plastic",
                         writes="bm.diss_plastic bm.beta_p" if write else ""))
    if P.has_damping:
        out.append(stage("bending_damping", reads=f"st.v bm.omega bm.c bm.diss_damping out.f bm.torque {fd}",
                         writes=f"out.f bm.torque {fd} " + ("bm.diss_damping" if write else "")))
    if P.has_loads:
        out.append(stage("eval_moment_loads",
                         reads="ctl.n_loads loads.node loads.ramp loads.sched_start loads.sched_len loads.sched_t "
                               "loads.sched_f bm.load_moment bm.omega bm.work bm.torque " + ("ctl.load_level" if P.static else ""),
                         writes="bm.torque " + ("bm.work" if write else "")))
    return out


@declares(_beams_stages, over="ctl.n_particles")
@ti.func
def beams_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Before the supports: (in a Verlet step) the opening of θ; then the moment loads and every
    beam's moments and shear. Serial (the fused layout): sums in a fixed order."""
    n = d.ctl.n_particles[None]
    if ti.static(opt.closing and P.integrator.forces_after_opening):
        dtr = ti.cast(dt, P.real)
        for i in range(n):
            if d.bm.turn[i]:
                d.bm.theta[i], d.bm.omega[i] = P.integrator.open(d.bm.theta[i], d.bm.omega[i], d.bm.alpha[i], dtr)
    for i in range(n):
        d.bm.torque[i] = 0.0
    if ti.static(P.has_loads):
        for q in range(d.ctl.n_loads[None]):
            fac = forces.scaling(d.loads, d.loads.ramp[q], d.loads.sched_start[q], d.loads.sched_len[q], t)
            if ti.static(P.static):
                fac *= d.ctl.load_level[None]
            M = d.bm.load_moment[q] * ti.cast(fac, P.real)
            node = d.loads.node[q]
            d.bm.torque[node] += M
            if ti.static(opt.write):
                d.bm.work[None] += ti.cast(M * d.bm.omega[node], ti.f64) * dt
    acc = ti.Vector([0.0, 0.0], ti.f64)
    for q in range(d.bm.n_beams[None]):
        acc += eval_beam(P, d, d.bm.beam[q], opt.write)
    if ti.static(opt.write):
        d.bm.diss_damping[None] += acc[0] * dt
        d.bm.diss_plastic[None] += acc[1]


def _turn_stages(P, opt):
    """apply_rz_supports (the rotational supports, α = J⁻¹·moment), then (in a step) the closing of θ."""
    # the moments' share of the residual is a max onto the supports' (ctl.residual read too)
    out = [stage("apply_rz_supports", reads="bm.turn bm.rz bm.torque bm.inv_J bm.omega bm.inv_len "
                                            + ("ctl.residual" if P.track_residual else ""),
                 carried="bm.reaction_m",
                 writes="bm.reaction_m " + ("bm.alpha bm.omega " if opt.write else "")
                        + ("ctl.residual" if P.track_residual else ""))]
    if opt.write and opt.closing:
        out.append(stage("turn", reads="bm.theta bm.omega bm.alpha", writes="bm.theta bm.omega"))
    return out


@declares(_turn_stages, over="ctl.n_particles")
@ti.func
def turn_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """After the supports: each turning particle's angular acceleration J⁻¹·(net moment), or, on
    an rz support, the reaction moment −(net moment) and ω = 0; the moments' share of the
    equilibrium residual (|moment| / the longest beam at the particle, a force); in a step the
    integrator's closing of θ."""
    for i in range(d.ctl.n_particles[None]):
        if d.bm.turn[i]:
            a = d.bm.torque[i] * d.bm.inv_J[i]
            w = d.bm.omega[i]
            if d.bm.rz[i]:
                d.bm.reaction_m[i] = -d.bm.torque[i]
                a, w = 0.0, 0.0
            elif ti.static(P.track_residual):
                ti.atomic_max(d.ctl.residual[None], ti.cast(ti.abs(d.bm.torque[i] * d.bm.inv_len[i]), ti.f64))
            if ti.static(opt.write):
                d.bm.alpha[i] = a
                d.bm.omega[i] = w
                if ti.static(opt.closing):
                    d.bm.theta[i], d.bm.omega[i] = P.integrator.close(d.bm.theta[i], w, a, ti.cast(dt, P.real))


@ti.func
def add_rotational_ke(P: ti.template(), d: ti.template()):
    """Static mode's kinetic damping: J·ω² of the turning particles added to the peak detector's
    sum (Σ m·v², as engine/core/stages.py counts it)."""
    for i in range(d.ctl.n_particles[None]):
        if d.bm.turn[i]:
            d.ctl.ke[None] += ti.cast(d.bm.J[i] * d.bm.omega[i] * d.bm.omega[i], ti.f64)


@ti.kernel
def measure_kernel(P: ti.template(), d: ti.template()):
    """Rotational kinetic energy ½Jω² and bending strain energy (elastic end rotations) [J]."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        kin, strain = ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64)
        for i in range(d.ctl.n_particles[None]):
            if d.bm.turn[i]:
                w = ti.cast(d.bm.omega[i], ti.f64)
                kin += 0.5 * ti.cast(d.bm.J[i], ti.f64) * w * w
        for q in range(d.bm.n_beams[None]):
            r = d.bm.beam[q]
            i, j = d.rods.i[r], d.rods.j[r]
            dx = d.st.x[j] - d.st.x[i]
            e = dx / ti.sqrt(dx.dot(dx))
            e0 = d.bm.e0[r]
            psi = ti.atan2(e0[0] * e[1] - e0[1] * e[0], e0[0] * e[0] + e0[1] * e[1])
            bp = d.bm.beta_p[r]
            ea = ti.cast(wrap(d.bm.theta[i] - psi) - bp[0], ti.f64)
            eb = ti.cast(wrap(d.bm.theta[j] - psi) - bp[1], ti.f64)
            Ma, Mb = end_moments(ti.cast(d.bm.k[r], ti.f64), d.bm.rel[r], ea, eb)
            strain += 0.5 * (Ma * ea + Mb * eb)
        d.bm.energy[0] = kin
        d.bm.energy[1] = strain


# -- host side (Simulation's hooks) ---------------------------------------------------------
def upload(sim, model, batch):
    """The frame's constants of `model` into the simulation's beam fields (rods in engine order)."""
    P, bm, caps, r_ = sim.plan, sim.d.bm, sim.caps, sim.np_real
    N, R, L = caps["particles"], caps["rods"], caps["loads"]
    b = model.beams
    o = sim.rod_order
    pad = lambda a, n, fill=0: _pad(np.asarray(a), n, fill)
    on = b.is_beam[o] if P.has_rods else np.zeros(0, bool)
    bm.n_beams[None] = int(on.sum())
    batch.put(bm.beam, pad(np.flatnonzero(on).astype(np.int32), R))
    J = b.inertia
    turn = b.rotation_dof(model) & P.has_rods
    batch.put(bm.turn, pad(turn.astype(np.int32), N))
    batch.put(bm.rz, pad(b.rz.astype(np.int32), N))
    batch.put(bm.J, pad(J.astype(r_), N))
    with np.errstate(divide="ignore"):
        inv = np.where(turn & (J > 0), 1.0 / np.where(J > 0, J, 1.0), 0.0)
    batch.put(bm.inv_J, pad(inv.astype(r_), N))
    longest = np.zeros(model.n_particles)
    for e in (0, 1):
        np.maximum.at(longest, model.rod_nodes[b.is_beam, e], model.rest_length[b.is_beam])
    batch.put(bm.inv_len, pad(np.where(longest > 0, 1.0 / np.where(longest > 0, longest, 1), 0).astype(r_), N))
    batch.put(bm.load_moment, pad(b.load_moment.astype(r_), L))
    L0 = model.rest_length[o]
    batch.put(bm.k, pad((b.EI[o] / L0).astype(r_), R))
    batch.put(bm.rel, pad((b.release[o, 0] * 1 + b.release[o, 1] * 2).astype(np.int32), R))
    batch.put(bm.Mp, pad(b.plastic_moment[o].astype(r_), R, np.inf))
    from engine.model.beams import bending_dashpot
    batch.put(bm.c, pad(bending_dashpot(model.damping, model.rest_length)[o].astype(r_), R))
    d = model.x0[model.rod_nodes[o, 1]] - model.x0[model.rod_nodes[o, 0]]
    e0 = d / np.sqrt((d ** 2).sum(axis=1))[:, None] if len(d) else np.zeros((0, 2))
    batch.put(bm.e0, pad(e0.astype(r_), R))
    bm.reaction_m.fill(0)


def remove(sim, engine_rods):
    """Sudden member loss of beams (engine indices): no bending stiffness, no dashpot from now."""
    bm = sim.d.bm
    for k in engine_rods:
        bm.k[k] = 0.0
        bm.c[k] = 0.0


def set_state(sim, state):
    bm, N, R, r_ = sim.d.bm, sim.caps["particles"], sim.caps["rods"], sim.np_real
    rot = state.rot
    n = len(state.x)
    if rot is None:
        rot = {"theta": np.zeros(n), "omega": np.zeros(n), "beta_p": np.zeros((len(state.eps_p), 2))}
    bm.theta.from_numpy(_pad(rot["theta"].astype(r_), N))
    bm.omega.from_numpy(_pad(rot["omega"].astype(r_), N))
    bm.alpha.fill(0)
    bm.beta_p.from_numpy(_pad(np.asarray(rot["beta_p"])[sim.rod_order].astype(r_), R))


def get_state(sim):
    bm, n, nr = sim.d.bm, sim.model.n_particles, sim.model.n_rods
    bp = np.empty((nr, 2))
    bp[sim.rod_order] = bm.beta_p.to_numpy()[:nr]
    return {"theta": bm.theta.to_numpy()[:n].astype(float), "omega": bm.omega.to_numpy()[:n].astype(float),
            "beta_p": bp}


def snapshot(sim):
    bm = sim.d.bm
    return {"theta": bm.theta.to_numpy(), "omega": bm.omega.to_numpy(), "alpha": bm.alpha.to_numpy(),
            "beta_p": bm.beta_p.to_numpy(), "ledgers": (bm.work[None], bm.diss_damping[None], bm.diss_plastic[None])}


def restore(sim, snap):
    bm = sim.d.bm
    for k in ("theta", "omega", "alpha", "beta_p"):
        getattr(bm, k).from_numpy(snap[k])
    bm.work[None], bm.diss_damping[None], bm.diss_plastic[None] = snap["ledgers"]


def reset_ledgers(sim):
    bm = sim.d.bm
    bm.work[None] = bm.diss_damping[None] = bm.diss_plastic[None] = 0.0


def add_energy(sim, e):
    """The frame's terms added to Simulation.measure's dict (kinetic, strain, work, dissipation)."""
    measure_kernel(sim.plan, sim.d)
    bm = sim.d.bm
    en = bm.energy.to_numpy()
    e["kinetic"] += float(en[0])
    e["strain"] += float(en[1])
    e["work_loads"] += float(bm.work[None])
    e["dissipated_damping"] += float(bm.diss_damping[None])
    e["dissipated_plastic"] += float(bm.diss_plastic[None])
    return e


def derived(sim):
    """End moments (R, 2) [N m] (model order; 0 for rods that do not bend) at the last refresh,
    shear (R,) [N], reaction moments (N,) [N m]."""
    bm, n, nr = sim.d.bm, sim.model.n_particles, sim.model.n_rods
    M = np.zeros((nr, 2))
    M[sim.rod_order] = bm.M.to_numpy()[:nr]
    M[~sim.model.beams.is_beam] = 0.0
    st = sim.get_state()
    d = st.x[sim.model.rod_nodes[:, 1]] - st.x[sim.model.rod_nodes[:, 0]]
    L = np.sqrt((d ** 2).sum(axis=1))
    rm = bm.reaction_m.to_numpy()[:n].astype(float)
    from engine.model.beams import hinges
    return {"moment": M, "shear": (M[:, 0] + M[:, 1]) / L, "reaction_moment": np.where(sim.model.beams.rz, rm, 0.0),
            "hinge": hinges(sim.model.beams, M)}


def _pad(a, n, fill=0):
    out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
    out[: len(a)] = a
    return out


def wrap_np(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi
