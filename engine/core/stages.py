"""The step as a list of named loops, built once from the plan (paper section 2.1).

A `Loop` is one parallel loop (or one serial block) of the step; its name joins the stages it
runs with "+" ("eval_rod_forces+plasticity+eval_rod_damping" is one loop over the rods doing
Hooke, the return map and the damping). `step_loops(P)` is what the step kernel runs, in order,
and `engine.passes` in every result is printed from that same list. Typical lists:

    verlet, fused      kick_drift+clear_forces+eval_gravity → eval_loads → eval_rod_forces+… →
                       apply_supports+kick
    verlet, gather     kick_drift → eval_loads_ext → eval_rods_store+… →
                       gather_particles+eval_gravity+apply_supports+kick+kick_drift_next (the next step's opening)
    taylor2 / euler    clear_forces+… → eval_loads → eval_rod_forces+… → apply_supports+integrate_…
    contacts           solve_collisions, solve_walls (verlet: after the drift; else after the update)
    static mode        … → kinetic_damping → check_equilibrium

Every loop function has the signature (P, d, t, dt, drift_next, opt): the plan, the device
fields (engine/core/device.py), the force time, the step, whether the two-pass gather also takes the
next step's opening (run time), and the loop's compile-time options `opt`.
"""
from typing import NamedTuple

import taichi as ti

from engine.core.kernels import beams, contacts, forces


class Opt(NamedTuple):
    write: bool = True      # a step or a prime writes a, v, εp; a refresh writes only f, fd, reactions
    closing: bool = False   # the integrator's closing runs in this (particle) loop
    merge: bool = False     # …followed by the next step's opening when drift_next ≠ 0


class Loop(NamedTuple):
    name: str
    run: object             # a ti.func (P, d, t, dt, drift_next, opt)
    opt: Opt = Opt()


def _join(*parts):
    return "+".join(p for part in parts for p in ([part] if isinstance(part, str) else part))


def _rod_parts(P):
    return [n for n, on in (("plasticity", P.has_plasticity), ("eval_rod_damping", P.has_damping)) if on]


def _closing_name(P):
    return "kick" if P.integrator.forces_after_opening else f"integrate_{P.integrator.name}"


# -- loops that are not force stages ----------------------------------------------------------
@ti.func
def opening_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """The integrator's opening (Verlet: half kick + drift) for every particle; in the scatter
    layouts it also starts the force buffers (f = m·g), saving a loop."""
    for i in range(d.ctl.n_particles[None]):
        P.integrator.opening(P, d.st, i, ti.cast(dt, P.real))
        if ti.static(P.clear_in_opening):
            forces.start_forces(P, d.pt, d.ctl, d.out, i, True)


@ti.func
def closing_loop(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    """The integrator's closing as its own loop: a scene with no force stage (a stays 0)."""
    for i in range(d.ctl.n_particles[None]):
        P.integrator.closing(P, d.st, i, ti.cast(dt, P.real))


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
        out.append(Loop("solve_collisions", contacts.collisions_loop))
    if P.has_walls:
        out.append(Loop("solve_walls", contacts.walls_loop))
    return out


def force_loops(P, mode="step"):
    """The loops of one force evaluation. mode: "step" (inside a step: the integrator's closing
    runs in the particle loop), "prime" (writes a and εp, no closing) or "refresh" (forces,
    reactions and rod forces only; writes no state)."""
    write, closing = mode != "refresh", mode == "step"
    g = ["eval_gravity"] if P.has_gravity else []
    close = [_closing_name(P)] if closing else []
    loops = []
    if P.rods_by == "store" and write:
        if P.has_loads:
            loops.append(Loop("eval_loads_ext", forces.loads_ext_loop))
        if P.has_rods:
            loops.append(Loop(_join("eval_rods_store", _rod_parts(P)), forces.rods_store_loop))
        merge = closing and P.merge_opening
        loops.append(Loop(_join("gather_particles", g, "apply_supports", close, ["kick_drift_next"] if merge else []),
                          forces.gather_loop, Opt(True, closing, merge)))
        return loops
    if P.rods_by in ("store", "both_ends"):
        loops.append(Loop(_join("gather_forces_both_ends", g, _rod_parts(P) if P.has_rods else []),
                          forces.both_ends_loop, Opt(write)))
        if P.has_loads:
            loops.append(Loop("eval_loads", forces.loads_loop))
    else:
        if not (closing and P.clear_in_opening):
            loops.append(Loop(_join("clear_forces", g), forces.clear_loop, Opt(write)))
        if P.has_loads:
            loops.append(Loop("eval_loads", forces.loads_loop))
        if P.has_rods:
            loops.append(Loop(_join("eval_rod_forces", _rod_parts(P)), forces.scatter_loop, Opt(write)))
    if P.beams:                                   # frames: moments and shear, then rotations
        loops.append(Loop(beams.loop_names(P)[0], beams.beams_loop, Opt(write, closing)))
    loops.append(Loop(_join("apply_supports", close), forces.supports_loop, Opt(write, closing)))
    if P.beams:
        loops.append(Loop(_join(beams.loop_names(P)[1], ["turn"] if closing else []), beams.turn_loop, Opt(write, closing)))
    return loops


def step_loops(P, opening_done=False):
    """The loops of one step, in order. `opening_done`: the previous step's particle pass already
    took this step's opening (`P.merge_opening`)."""
    integ = P.integrator
    loops = []
    if integ.forces_after_opening:
        if not opening_done:
            loops.append(Loop(_join("kick_drift", ["clear_forces"] + (["eval_gravity"] if P.has_gravity else [])
                                    if P.clear_in_opening else []), opening_loop))
        loops += contact_loops(P)
        if P.has_forces:
            loops += force_loops(P, "step")
    else:
        loops += force_loops(P, "step") if P.has_forces else [Loop(_closing_name(P), closing_loop)]
        loops += contact_loops(P)
    if P.static:
        loops.append(Loop("kinetic_damping", kinetic_damping_loop))
    if P.track_residual:
        loops.append(Loop("check_equilibrium", equilibrium_loop))
    return loops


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
