"""The force method on a frame (docs/frames.md): the redundant a support component, a reaction
force (x, y) or a reaction moment (rz). The three stages as for trusses
(engine/lessons/force_method.py): (0) the frame under its load, (1) the base frame (the component
freed) under the load, (2) the base frame under the unit action, a unit force along +x/+y or a
unit counter-clockwise moment at the freed support. Δ is that component's displacement [m] or
rotation [rad]; Δ0 = Δ1 + X·Δ2 gives X, the reaction [N] or reaction moment [N m].

Each stage is an engine run to equilibrium in the linear range (engine/lessons/frame_stages.py)
with the frame solve beside it: X from the engine's Δs, `X_stages_exact` from the frame solve's
Δs of the same three stages, and `X_exact` from the frame solve of the whole frame. The
superposition check is on the bending moments, M0 = M1 + X·M2 (every beam end), relative to the
largest |M0|.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.analysis.stiffness_sparse import Mechanism
from engine.lessons import frame_stages
from engine.lessons.force_method import FORMAT, STAGE_NAMES, ForceMethodError, ForceMethodResult, Stage
from engine.model.model import State

AXES = frame_stages.AXES


def parse_redundant(model, text):
    """'support:A.rz' → ("support", (i, 2)); x, y, rz. A rod redundant is for trusses."""
    kind, _, name = text.partition(":")
    if kind == "rod":
        raise ForceMethodError(f"--redundant {text}: on a frame the redundant is a support component "
                               "(support:NODE.x|y|rz) so far; a rod redundant takes a truss")
    if kind != "support":
        raise ForceMethodError(f"--redundant {text}: expected support:NODE.x|y|rz (a reaction force or moment)")
    node, _, comp = name.rpartition(".")
    if node not in model.particle_ids or comp not in AXES:
        raise ForceMethodError(f"--redundant {text}: expected support:NODE.x|y|rz")
    i, c = model.particle_ids.index(node), AXES.index(comp)
    if not frame_stages.support3(model)[i, c]:
        raise ForceMethodError(f"--redundant {text}: {node}.{comp} is not restrained, so it is no redundant")
    return "support", (i, c)


def label(model, which):
    return f"{model.particle_ids[which[0]]}.{AXES[which[1]]}"


@dataclass(frozen=True, eq=False)
class FrameStage(Stage):
    """A stage of the force method on a frame: `support` and `loads` have three components per
    particle (x, y, rz; [N, N, N m]), `R` too (the third a reaction moment); besides the axial
    forces N, each beam's end moments `moment` (R, 2) [N m] and `shear` (R,) [N], and the
    particles' rotations `theta` (N,) [rad], all per the stage's own load (as N)."""
    moment: np.ndarray = None
    shear: np.ndarray = None
    theta: np.ndarray = None
    release: np.ndarray = None

    @property
    def moment_drawn(self):
        return self.moment * self.factor

    def frame_model(self, model):
        return frame_stages.stage_model(model, self.support, self.release, self.loads)

    def frame_state(self):
        f = self.factor
        x = self.x_drawn
        rot = {"theta": self.theta * f, "omega": np.zeros_like(self.theta),
               "beta_p": np.zeros((len(self.rods), 2))}
        R = self.R * f
        return (State(x, np.zeros_like(x), np.zeros(len(self.rods)), 0.0, rot),
                {"rod_force": self.N * f, "reaction": R[:, :2], "reaction_moment": R[:, 2],
                 "moment": self.moment * f, "shear": self.shear * f,
                 "hinge": np.zeros((len(self.rods), 2), bool), "removed": np.zeros(len(self.rods), bool)})


@dataclass(frozen=True, eq=False)
class FrameForceMethodResult(ForceMethodResult):
    X_stages_exact: float = 0.0     # X from the frame solve's Δ0, Δ1, Δ2 of the same stages
    exact_moment: np.ndarray = None  # (R, 2) [N m], the frame solve of the whole frame

    @property
    def units(self):
        """(unit of Δ0 and Δ1, of Δ2, of X): a force or a moment redundant."""
        return ("rad", "rad/(N m)", "N m") if self.which[1] == 2 else ("m", "m/N", "N")

    def to_json(self) -> dict:
        model = self.model
        sup = frame_stages.support3(model)
        sup_nodes = np.flatnonzero(sup.any(axis=1))
        beams = np.flatnonzero(model.beams.is_beam)

        def stage_json(s):
            return {"rods": {rid: float(s.N[r]) for r, rid in enumerate(model.rod_ids)},
                    "moments": {model.rod_ids[r]: [float(v) for v in s.moment[r]] for r in beams},
                    "reactions": {model.particle_ids[i]: [float(v) for v in s.R[i]] for i in sup_nodes}}
        return {
            "format": FORMAT, "scene": model.name, "redundant": self.redundant, "X": self.X, "X_exact": self.X_exact,
            "X_stages_exact": self.X_stages_exact, "unit": self.units[2],
            "relative_error": self.relative_error,
            "delta": {str(k): d for k, d in enumerate(self.delta)},
            "stages": {str(k): stage_json(s) for k, s in enumerate(self.stages)},
            "superposition_residual": self.superposition_residual,
            "exact": {"rods": {rid: float(self.exact_N[r]) for r, rid in enumerate(model.rod_ids)},
                      "moments": {model.rod_ids[r]: [float(v) for v in self.exact_moment[r]] for r in beams}},
        }


def force_method(model, redundant: str) -> FrameForceMethodResult:
    kind, which = parse_redundant(model, redundant)
    F = frame_stages.loads3(model)
    if not np.any(F):
        raise ForceMethodError("the scene has no loads: the force method needs a loaded structure")
    sup0, rel = frame_stages.support3(model), model.beams.release
    name = label(model, which)
    try:
        exact0 = frame_stages.exact(model, sup0, rel, F)
    except Mechanism:
        raise ForceMethodError("the original frame is already a mechanism: nothing is redundant")
    sup1 = sup0.copy()
    sup1[which] = False
    try:
        frame_stages.exact(model, sup1, rel, F)
    except Mechanism:
        raise ForceMethodError(f"releasing {name} leaves the frame a mechanism (it can move without "
                               "bending or straining a member): it is not a redundant; choose another "
                               "support component")
    unit = np.zeros_like(F)
    unit[which] = 1.0
    runs, sim = [], None
    for sup, load in ((sup0, F), (sup1, F), (sup1, unit)):
        out = frame_stages.run_stage(model, sup, rel, load, ForceMethodError, reuse=sim)
        sim = out["sim"]
        runs.append(out)
    i, c = which
    d = [s["u"][i, c] for s in runs]
    dl = [s["lin"]["u"][i, c] for s in runs]
    X = (d[0] - d[1]) / d[2]
    X_lin = (dl[0] - dl[1]) / dl[2]
    X_exact = float(exact0["reaction"][i, c])
    M0, M1, M2 = (s["moment"] for s in runs)
    resid = float(np.abs(M0 - (M1 + X * M2)).max() / max(np.abs(M0).max(), 1e-300))
    where = ((sup0, F, 1.0), (sup1, F, 1.0), (sup1, unit * X, X))
    stages = [FrameStage(index=k, name=STAGE_NAMES[k], rods=np.arange(model.n_rods), support=s_, loads=f_,
                         N=s["N"], R=s["reaction"], x=model.x0 + s["u"][:, :2], x0=model.x0, delta=float(dk),
                         factor=float(fac), steps=int(s["steps"]), moment=s["moment"], shear=s["shear"],
                         theta=s["u"][:, 2], release=rel)
              for k, (s, dk, (s_, f_, fac)) in enumerate(zip(runs, d, where))]
    return FrameForceMethodResult(
        model=model, redundant=redundant, kind=kind, which=which, label=name, X=float(X), X_exact=X_exact,
        relative_error=float(abs(X - X_exact) / max(abs(X_exact), 1e-300)), superposition_residual=resid,
        stages=stages, exact_N=np.asarray(exact0["N"], float), X_stages_exact=float(X_lin),
        exact_moment=np.asarray(exact0["moment"], float))
