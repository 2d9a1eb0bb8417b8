"""Linear-range engine runs of a frame (docs/frames.md), shared by the influence lines and the
force method on frames: a stage model (the frame's beams and rods, its supports and rz with some
released, hinges inserted, constant nodal forces and moments, elastic), its scale into the
linear range, and one run to equilibrium in the engine's static mode, scaled back.

Vectors here have three components per particle, [fx, fy, m] (loads [N, N, N m]) and
[ux, uy, θ] (displacements [m, m, rad]); a support is (N, 3) bool, x, y and rz.

The scale: a frame under a transverse load has next to no axial strain, so the trusses' measure
(the largest |N|/EA, engine/lessons/force_method.py) would scale its load without bound. A beam's
nonlinearity (the co-rotational law: the chord turns, the end rotations are taken small) grows
with its rotations, so the measure here is the largest of |N|/EA, |M|·L/EI (a beam's end
rotation under its end moment) and the particles' |θ| of the exact linear solve, scaled to
TARGET_STRAIN (1e-5): rotations of 1e-5 rad, where the neglected terms are ~1e-10 relative.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from engine.analysis import frame_statics
from engine.lessons.force_method import TARGET_STRAIN, run_to_equilibrium, stage_settings

AXES = ("x", "y", "rz")


def support3(model):
    """(N, 3) bool: the model's x, y and rz restraints."""
    return np.concatenate([model.support, model.beams.rz[:, None]], axis=1)


def loads3(model):
    """(N, 3) the scene's nodal forces and moments at their full value (ramps and schedules at
    factor 1), gravity left out [N, N, N m]."""
    F = np.zeros((model.n_particles, 3))
    F[:, :2] = model.nodal_loads()
    if model.n_loads:
        np.add.at(F[:, 2], model.load_node, model.beams.load_moment)
    return F


def exact(model, support, release, F, rods=None):
    """The frame solve (engine/analysis/frame_statics.py) with `support` (N, 3) and `release`
    (R, 2) in place of the model's, under F (N, 3); no pre-strain."""
    b = model.beams
    return frame_statics.solve_frame(model.x0, support, model.rod_nodes, model.EA, b.EI, b.is_beam,
                                     release, F, None, rods)


def peak_measure(model, sol):
    """The largest of |N|/EA, |M|·L/EI over the beams and |θ| of a linear solution (above)."""
    b = model.beams
    L = model.rest_length
    top = float(np.abs(sol["N"] / model.EA).max()) if model.n_rods else 0.0
    if b.is_beam.any():
        top = max(top, float((np.abs(sol["moment"][b.is_beam]).max(axis=1) * L[b.is_beam] / b.EI[b.is_beam]).max()))
    return max(top, float(np.abs(sol["u"][:, 2]).max()))


def stage_model(model, support, release, F):
    """The model of one stage: the frame with `support` (N, 3) and `release` (R, 2), the
    constant nodal loads F (N, 3) (no gravity, no ramp, no schedule), elastic (no plastic
    moment, no yield, no buckling). Static mode replaces the masses and zeroes the damping
    (engine/analysis/frame_statics.relaxation_model), so they stay the scene's here."""
    nodes = np.flatnonzero(np.any(F != 0, axis=1))
    b = replace(model.beams, rz=np.asarray(support[:, 2], bool).copy(), release=np.asarray(release, bool).copy(),
                plastic_moment=np.full(model.n_rods, np.inf), load_moment=F[nodes, 2].astype(float))
    return model.with_changes(
        support=np.asarray(support[:, :2], bool).copy(), beams=b,
        yield_tension=np.full(model.n_rods, np.inf), yield_compression=np.full(model.n_rods, np.inf),
        euler_load=None,
        load_node=nodes.astype(np.int32), load_force=F[nodes, :2].astype(float),
        load_ramp=np.zeros(len(nodes)), load_sched_start=np.full(len(nodes), -1, np.int32),
        load_sched_len=np.zeros(len(nodes), np.int32), sched_t=np.zeros(0), sched_f=np.zeros(0),
        gravity=np.zeros(2))


def run_stage(model, support, release, F, error, what="a stage", tolerance=1e-10, reuse=None, lin=None):
    """One engine run to equilibrium of the stage (support, release, F), its loads scaled so the
    peak measure (above) is TARGET_STRAIN, the results scaled back. `reuse`: a simulation to
    upload into (compiled for a stage of the same frame). `lin`: the stage's frame solve, if
    already made. Returns dict N (R,), moment (R, 2), shear (R,), reaction (N, 3), u (N, 3)
    [m, m, rad] scaled back, steps, scale, lin, sim."""
    lin = exact(model, support, release, F) if lin is None else lin
    peak = peak_measure(model, lin)
    k = TARGET_STRAIN / peak if peak > 0 else 1.0
    sm = stage_model(model, support, release, F * k)
    st = stage_settings(sm, tolerance)
    from engine.run.runner import make_simulation
    sim = make_simulation(sm, st, reuse=reuse)
    out = run_to_equilibrium(sim, st, what, error)
    d = out.derived
    u = np.zeros((model.n_particles, 3))
    u[:, :2] = out.state.x - model.x0
    u[:, 2] = out.state.rot["theta"]
    R = np.concatenate([np.where(support[:, :2], d["reaction"], 0.0),
                        np.where(support[:, 2], d["reaction_moment"], 0.0)[:, None]], axis=1)
    return {"N": d["rod_force"] / k, "moment": d["moment"] / k, "shear": d["shear"] / k,
            "reaction": R / k, "u": u / k, "steps": out.steps, "scale": k, "lin": lin, "sim": sim}
