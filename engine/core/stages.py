"""The step as a list of named loops, built once from the plan (paper section 2.1).

A `Loop` is one parallel loop (or one serial block) of the step, running one or more stages: its
loop function declares them (`@declares`, engine/core/access.py: each stage's name and the device
fields it reads and writes), and the loop's name joins their names with "+"
("eval_rod_forces+plasticity+eval_rod_damping" is one loop over the rods doing Hooke, the return
map and the damping). `step_loops(P)` is what the step kernel runs, in order, and
`engine.passes` in every result is printed from that same list. Typical lists:

    verlet, fused      kick_drift+clear_forces+eval_gravity → eval_loads → eval_rod_forces+… →
                       apply_supports+kick
    verlet, gather     kick_drift → eval_loads_ext → eval_rods_store+… →
                       gather_particles+eval_gravity+apply_supports+kick+kick_drift_next (the next step's opening)
    taylor2 / euler    clear_forces+… → eval_loads → eval_rod_forces+… → apply_supports+integrate_…
    contacts           solve_collisions, solve_walls (verlet: after the drift; else after the update)
    static mode        … → kinetic_damping → check_equilibrium

Every loop function has the signature (P, d, t, dt, drift_next, opt): the plan, the device
fields (engine/core/device.py), the force time, the step, whether another step of the same
advance() follows (run time: the two-pass gather then takes its opening and leaves a in registers,
`P.merge_opening`, `P.a_per_block`), and the loop's compile-time options `opt`.
"""
from typing import NamedTuple

import taichi as ti

from engine.core.access import declares, stage
from engine.core.kernels import beams, contacts, forces


class Opt(NamedTuple):
    write: bool = True      # a step or a prime writes a, v, εp; a refresh writes only f, fd, reactions
    closing: bool = False   # the integrator's closing runs in this (particle) loop
    merge: bool = False     # …followed by the next step's opening when drift_next ≠ 0


class Loop(NamedTuple):
    run: object             # a ti.func (P, d, t, dt, drift_next, opt) carrying `.stages`
    opt: Opt = Opt()
    stages: tuple = ()      # the Stages it runs (engine/core/access.py), from `run.stages(P, opt)`

    @property
    def name(self) -> str:
        return "+".join(s.name for s in self.stages)

    @property
    def reads(self) -> frozenset:
        return frozenset().union(*(s.reads for s in self.stages))

    @property
    def writes(self) -> frozenset:
        return frozenset().union(*(s.writes for s in self.stages))


def loop(P, run, opt=Opt()) -> Loop:
    """The loop function `run` with options `opt`, with the stages it declares for plan P."""
    return Loop(run, opt, run.stages(P, opt))


# -- loops that are not force stages ----------------------------------------------------------
def _opening_stages(P, opt):
    clear = [forces.clear_stage(P, True)] + ([forces.gravity_stage(P)] if P.has_gravity else [])
    return [P.integrator.opening_stage(P)] + (clear if P.clear_in_opening else [])


@declares(_opening_stages, over="ctl.n_particles")
@ti.func
def opening_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """The integrator's opening (Verlet: half kick + drift) for every particle; in the scatter
    layouts it also starts the force buffers (f = m·g), saving a loop."""
    for i in range(d.ctl.n_particles[None]):
        P.integrator.opening(P, d.st, i, ti.cast(dt, P.real))
        if ti.static(P.clear_in_opening):
            forces.start_forces(P, d.pt, d.ctl, d.out, i, True)


@declares(lambda P, opt: [P.integrator.closing_stage(P)], over="ctl.n_particles")
@ti.func
def closing_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """The integrator's closing as its own loop: a scene with no force stage (a stays 0)."""
    for i in range(d.ctl.n_particles[None]):
        P.integrator.closing(P, d.st, i, ti.cast(dt, P.real))


def _kinetic_damping_stages(P, opt):
    bm = "bm.turn bm.J bm.omega" if P.beams else ""
    return [stage("kinetic_damping", reads=f"pt.mass st.v ctl.ke_prev ctl.ke_resets {bm}",
                  writes="ctl.ke ctl.ke_prev ctl.ke_resets st.v " + ("bm.omega" if P.beams else ""))]


@declares(_kinetic_damping_stages, over="ctl.n_particles")
@ti.func
def kinetic_damping_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Dynamic relaxation: at each peak of the kinetic energy, stop every particle."""
    d.ctl.ke[None] = 0.0
    for i in range(d.ctl.n_particles[None]):
        d.ctl.ke[None] += ti.cast(d.pt.mass[i] * d.st.v[i].dot(d.st.v[i]), ti.f64)
    if ti.static(P.beams):
        beams.add_rotational_ke(P, d)
    for _ in range(1):
        if d.ctl.ke[None] < d.ctl.ke_prev[None]:
            d.ctl.ke_prev[None] = 0.0
            d.ctl.ke[None] = -1.0
            d.ctl.ke_resets[None] += 1
        else:
            d.ctl.ke_prev[None] = d.ctl.ke[None]
    for i in range(d.ctl.n_particles[None]):
        if d.ctl.ke[None] < 0:
            d.st.v[i] = ti.Vector.zero(P.real, P.dim)
            if ti.static(P.beams):
                d.bm.omega[i] = 0.0


@declares(lambda P, opt: [stage("check_equilibrium",
                                reads="ctl.settle_time ctl.residual ctl.eq_threshold ctl.eq_count",
                                writes="ctl.eq_count ctl.stop_flag")])
@ti.func
def equilibrium_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """Counts the steps in a row whose residual (after the settle time) is below the threshold;
    20 in a row stop the run."""
    if t >= d.ctl.settle_time[None] and d.ctl.residual[None] < d.ctl.eq_threshold[None]:
        d.ctl.eq_count[None] += 1
    else:
        d.ctl.eq_count[None] = 0
    if d.ctl.eq_count[None] >= 20:
        d.ctl.stop_flag[None] = 1


# -- the lists ------------------------------------------------------------------------------
def contact_loops(P):
    out = []
    if P.has_collisions:
        out.append(loop(P, contacts.collisions_loop))
    if P.has_walls:
        out.append(loop(P, contacts.walls_loop))
    return out


def force_loops(P, mode="step"):
    """The loops of one force evaluation. mode: "step" (inside a step: the integrator's closing
    runs in the particle loop), "prime" (writes a and εp, no closing) or "refresh" (forces,
    reactions and rod forces only; writes no state)."""
    write, closing = mode != "refresh", mode == "step"
    loops = []
    if P.rods_by == "store" and write:
        if P.has_loads:
            loops.append(loop(P, forces.loads_ext_loop))
        if P.has_rods:
            loops.append(loop(P, forces.rods_store_loop))
        loops.append(loop(P, forces.gather_loop, Opt(True, closing, closing and P.merge_opening)))
        return loops
    if P.rods_by in ("store", "both_ends"):
        loops.append(loop(P, forces.both_ends_loop, Opt(write)))
        if P.has_loads:
            loops.append(loop(P, forces.loads_loop))
    else:
        if not (closing and P.clear_in_opening):
            loops.append(loop(P, forces.clear_loop, Opt(write)))
        if P.has_loads:
            loops.append(loop(P, forces.loads_loop))
        if P.has_rods:
            loops.append(loop(P, forces.scatter_loop, Opt(write)))
    if P.beams:                                   # frames: moments and shear, then rotations
        loops.append(loop(P, beams.beams_loop, Opt(write, closing)))
    loops.append(loop(P, forces.supports_loop, Opt(write, closing)))
    if P.beams:
        loops.append(loop(P, beams.turn_loop, Opt(write, closing)))
    return loops


def step_loops(P, opening_done=False):
    """The loops of one step, in order. `opening_done`: the previous step's particle pass already
    took this step's opening (`P.merge_opening`)."""
    loops = []
    if P.integrator.forces_after_opening:
        if not opening_done:
            loops.append(loop(P, opening_loop))
        loops += contact_loops(P)
        if P.has_forces:
            loops += force_loops(P, "step")
    else:
        loops += force_loops(P, "step") if P.has_forces else [loop(P, closing_loop)]
        loops += contact_loops(P)
    if P.static:
        loops.append(loop(P, kinetic_damping_loop))
    if P.track_residual:
        loops.append(loop(P, equilibrium_loop))
    return loops


# What one step computes afresh (forces, stored rod forces, the loads' buffer, accelerations, the
# residual, the frame's moments): a loop may read one only after the loop that writes it for this
# step, unless it declares the read `carried` (the value an earlier step left, on purpose).
PER_STEP = frozenset({"out.f", "out.fd", "out.rod_fvec", "out.fext", "st.a", "ctl.residual",
                      "bm.torque", "bm.alpha"})


def order_problems(loops, per_step=PER_STEP) -> list:
    """Where a list of loops uses a per-step quantity out of order: one message per pair, naming
    both loops. A quantity is started by the stages that write it without reading it (clear_forces:
    f = 0), added to by those that read and write it (eval_loads: f += …) and used by those that
    only read it (apply_supports): starters come before every stage that reads it, and every
    writer before a stage that only reads it. Stages run in list order (within a loop, in the
    order it lists them: each element goes through them in turn); carried reads are exempt."""
    flat = [(lp.name, s) for lp in loops for s in lp.stages]
    problems = []
    for k, (name, s) in enumerate(flat):
        for f in sorted((s.reads - s.carried) & per_step):
            for wname, w in flat[k + 1:]:
                if f in w.writes and (f not in w.reads or f not in s.writes):
                    problems.append(f"{name} (stage {s.name}) reads {f} before {wname} "
                                    f"(stage {w.name}) writes it for this step")
    return problems


def passes(P) -> tuple:
    """The names of the step's loops, in order (`engine.passes` of a result)."""
    return tuple(loop.name for loop in step_loops(P))


def stage_names(passes) -> list:
    """The stage names of a pass list ("a+b" is one loop running stages a and b)."""
    return [s for p in passes for s in p.split("+")]


@ti.func
def run_loops(P: ti.template(), d: ti.template(), loops: ti.template(), t, dt, drift_next):
    for loop in ti.static(loops):
        loop.run(P, d, t, dt, drift_next, loop.opt)


@ti.kernel
def run_alone(P: ti.template(), d: ti.template(), loops: ti.template(), t: ti.f64, dt: ti.f64):
    """Any loops on their own, in one launch (kernel-level tests: one stage on a few fields)."""
    run_loops(P, d, loops, t, dt, 0)
