"""The force method on a frame (docs/frames.md): the redundant a support component, a reaction
force (x, y) or a reaction moment (rz), or an internal moment, a beam's end moment (a hinge
inserted there). The three stages as for trusses (engine/lessons/force_method.py): (0) the frame
under its load, (1) the base frame (the component freed, or the beam end released) under the
load, (2) the base frame under the unit action: a unit force along +x/+y or a unit
counter-clockwise moment at the freed support, or a unit pair of moments across the hinge (+1
counter-clockwise on the beam's end, −1 on the joint). Δ is that component's displacement [m] or
rotation [rad], or the rotation of the beam's end relative to its joint [rad]; Δ0 = Δ1 + X·Δ2
gives X, the reaction [N] or reaction moment [N m], or the end moment [N m] of the uncut frame
(the moment the joint exerts on the beam's end, counter-clockwise: the result file's `moment`).

The pair across a hinge, in the engine: a released end carries no moment, so the pair is put on
the released frame as its equivalent nodal loads, the way a load along a span is (the
fixed-end forces, reversed): with both nodes held, +1 on the free end turns it by 1/(4k)
(k = EI/L) and the beam's far node holds it with 1/2 (the carry-over), the shear 1.5/L between
them. So the released frame takes −1.5/L along the chord's normal n at the start, +1.5/L at the
end, −1/2 (moment) at the far node and the pair's −1 at the joint; its beam end forces are the
run's plus those of the held state (1 at the hinge, 1/2 at the far end, shear 1.5/L) — exact in
the linear theory, as fixed-end forces are. A joint that does not turn once released (a clamp
whose only beam is hinged) passes its −1 straight to its rz support: the reaction +1.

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
from engine.model.beams import ENDS, end_index, released_end_slope, rotation_dof
from engine.model.model import State

AXES = frame_stages.AXES


def parse_redundant(model, text):
    """'support:A.rz' → ("support", (i, 2)), x, y, rz; 'hinge:AC.start' → ("hinge", (r, 0)), the
    end start, end or the id of its particle. A rod redundant is for trusses."""
    kind, _, name = text.partition(":")
    if kind == "rod":
        raise ForceMethodError(f"--redundant {text}: on a frame the redundant is a support component "
                               "(support:NODE.x|y|rz) or a beam's end moment (hinge:BEAM.start|end) so far; "
                               "a rod redundant takes a truss")
    if kind == "hinge":
        return "hinge", parse_hinge(model, text, name)
    if kind != "support":
        raise ForceMethodError(f"--redundant {text}: expected support:NODE.x|y|rz (a reaction force or moment) "
                               "or hinge:BEAM.start|end (a beam's end moment)")
    node, _, comp = name.rpartition(".")
    if node not in model.particle_ids or comp not in AXES:
        raise ForceMethodError(f"--redundant {text}: expected support:NODE.x|y|rz")
    i, c = model.particle_ids.index(node), AXES.index(comp)
    if not frame_stages.support3(model)[i, c]:
        raise ForceMethodError(f"--redundant {text}: {node}.{comp} is not restrained, so it is no redundant")
    return "support", (i, c)


def parse_hinge(model, text, name):
    """(r, e) of 'BEAM.start|end' (or the id of the end's particle): a rigid end of a beam whose
    other end is rigid too, at a joint something else holds in rotation."""
    rod, _, end = name.rpartition(".")
    if not rod:
        raise ForceMethodError(f"--redundant {text}: expected hinge:BEAM.start|end")
    if rod not in model.rod_ids:
        raise ForceMethodError(f"--redundant {text}: no rod '{rod}' in the scene")
    r = model.rod_ids.index(rod)
    b = model.beams
    if not b.is_beam[r]:
        raise ForceMethodError(f"--redundant {text}: '{rod}' is a truss rod (axial only): a hinge goes at "
                               "a beam's end (type: beam)")
    e = end_index(model, r, end)
    if e is None:
        ids = [model.particle_ids[i] for i in model.rod_nodes[r]]
        raise ForceMethodError(f"--redundant {text}: expected hinge:{rod}.start|end (or the id of its end "
                               f"particle, {ids[0]} or {ids[1]}), got '{end}'")
    pid = model.particle_ids[model.rod_nodes[r, e]]
    if b.release[r, e]:
        raise ForceMethodError(f"--redundant {text}: the {ENDS[e]} of '{rod}' (at {pid}) is released already "
                               "(a hinge in the scene): its moment is zero, no redundant")
    if b.release[r, 1 - e]:
        raise ForceMethodError(f"--redundant {text}: the other end of '{rod}' is released: hinged at both "
                               "ends it would carry no moment, so none across this hinge either")
    rel = b.release.copy()
    rel[r, e] = True
    h = model.rod_nodes[r, e]
    if not (rotation_dof(model.n_particles, model.rod_nodes, b.is_beam, rel)[h] or b.rz[h]):
        raise ForceMethodError(f"--redundant {text}: nothing else holds {pid}'s rotation (no other rigid beam "
                               "end, no rz support): the end moment there is zero already, no redundant")
    return r, e


def label(model, which, kind="support"):
    if kind == "hinge":
        return f"{model.rod_ids[which[0]]}.{ENDS[which[1]]}"
    return f"{model.particle_ids[which[0]]}.{AXES[which[1]]}"


def _chord(model, r):
    """(L0 [m], the chord's normal n (2,)) of beam r at rest."""
    i, j = model.rod_nodes[r]
    d = model.x0[j] - model.x0[i]
    L = float(np.hypot(d[0], d[1]))
    return float(model.rest_length[r]), np.array([-d[1], d[0]]) / L


def hinge_pair(model, r, e, release):
    """The unit pair across a hinge at end e of beam r (+1 on the beam's end, −1 on its joint) on
    the frame with `release` (that end released): (F (N, 3), the equivalent nodal loads [N, N m];
    held, the beam end forces and reactions of the held state to add to a run's: moment (R, 2)
    [N m], shear (R,) [N], reaction (N, 3)). The rule in the module's docstring."""
    L, n = _chord(model, r)
    i, j = model.rod_nodes[r]
    h, o = model.rod_nodes[r, e], model.rod_nodes[r, 1 - e]
    F = np.zeros((model.n_particles, 3))
    F[i, :2] -= 1.5 / L * n
    F[j, :2] += 1.5 / L * n
    F[o, 2] -= 0.5
    held = {"moment": np.zeros((model.n_rods, 2)), "shear": np.zeros(model.n_rods),
            "reaction": np.zeros((model.n_particles, 3))}
    held["moment"][r, e], held["moment"][r, 1 - e], held["shear"][r] = 1.0, 0.5, 1.5 / L
    if rotation_dof(model.n_particles, model.rod_nodes, model.beams.is_beam, release)[h]:
        F[h, 2] -= 1.0
    else:                                   # a joint that does not turn: its rz support takes it
        held["reaction"][h, 2] = 1.0
    return F, held


def relative_rotation(model, u, moment, r, e):
    """The rotation [rad] of beam r's released end e relative to its joint, from the stage's
    displacements u (N, 3) [m, m, rad] and that end's moment [N m] (engine/model/beams.py's
    released_end_slope about the chord's rotation ψ = (u_end − u_start)·n / L, linear)."""
    L, n = _chord(model, r)
    i, j = model.rod_nodes[r]
    h, o = model.rod_nodes[r, e], model.rod_nodes[r, 1 - e]
    psi = float((u[j, :2] - u[i, :2]) @ n) / L
    k = model.beams.EI[r] / L
    return psi + released_end_slope(u[o, 2] - psi, moment, k) - float(u[h, 2])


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
    pair: tuple = None        # (beam, end) of the unit pair across a hinge (stage 2): drawn as a pair,
                              # not as its equivalent nodal loads

    @property
    def moment_drawn(self):
        return self.moment * self.factor

    def frame_model(self, model):
        """The stage to draw; a pair across a hinge is drawn by the figure, not its equivalent
        nodal loads."""
        loads = self.loads if self.pair is None else np.zeros_like(self.loads)
        return frame_stages.stage_model(model, self.support, self.release, loads)

    def frame_state(self):
        f = self.factor
        x = self.x_drawn
        rot = {"theta": self.theta * f, "omega": np.zeros_like(self.theta),
               "beta_p": np.zeros((len(self.rods), 2))}
        R = self.R * f
        return (State(x, np.zeros_like(x), np.zeros(len(self.rods)), 0.0, rot),
                {"rod_force": self.N * f, "reaction": R[:, :2], "reaction_moment": R[:, 2],
                 "moment": self.moment * f, "shear": self.shear * f,
                 "hinge": np.zeros((len(self.rods), 2), bool), "removed": np.zeros(len(self.rods), bool),
                 "moment_pairs": [] if self.pair is None else [(*self.pair, f)]})


@dataclass(frozen=True, eq=False)
class FrameForceMethodResult(ForceMethodResult):
    X_stages_exact: float = 0.0     # X from the frame solve's Δ0, Δ1, Δ2 of the same stages
    exact_moment: np.ndarray = None  # (R, 2) [N m], the frame solve of the whole frame

    @property
    def units(self):
        """(unit of Δ0 and Δ1, of Δ2, of X): a force or a moment redundant."""
        moment = self.kind == "hinge" or self.which[1] == 2
        return ("rad", "rad/(N m)", "N m") if moment else ("m", "m/N", "N")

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
            "format": FORMAT, "scene": model.name, "redundant": self.redundant, "kind": self.kind,
            "label": self.label, "X": self.X, "X_exact": self.X_exact,
            "X_stages_exact": self.X_stages_exact, "unit": self.units[2],
            "delta_units": [self.units[0], self.units[0], self.units[1]],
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
    name = label(model, which, kind)
    try:
        exact0 = frame_stages.exact(model, sup0, rel, F)
    except Mechanism:
        raise ForceMethodError("the original frame is already a mechanism: nothing is redundant")
    sup1, rel1 = sup0.copy(), rel.copy()
    if kind == "hinge":
        rel1[which] = True
    else:
        sup1[which] = False
    try:
        frame_stages.exact(model, sup1, rel1, F)
    except Mechanism:
        what = f"a hinge at {name}" if kind == "hinge" else f"releasing {name}"
        raise ForceMethodError(f"{what} leaves the frame a mechanism (it can move without "
                               "bending or straining a member): it is not a redundant; choose another "
                               + ("beam end" if kind == "hinge" else "support component"))
    held = None
    if kind == "hinge":
        unit, held = hinge_pair(model, *which, rel1)
    else:
        unit = np.zeros_like(F)
        unit[which] = 1.0
    runs, sim = [], None
    for sup, rl, load in ((sup0, rel, F), (sup1, rel1, F), (sup1, rel1, unit)):
        out = frame_stages.run_stage(model, sup, rl, load, ForceMethodError, reuse=sim)
        sim = out["sim"]
        runs.append(out)
    if held is not None:                    # the pair's held state (above), per unit X
        for s in (runs[2], runs[2]["lin"]):
            s.update(moment=s["moment"] + held["moment"], shear=s["shear"] + held["shear"],
                     reaction=s["reaction"] + held["reaction"])
        # the beam's end turns with its joint in the uncut frame: Δ0 = 0
        d = [0.0] + [relative_rotation(model, s["u"], s["moment"][which], *which) for s in runs[1:]]
        dl = [0.0] + [relative_rotation(model, s["lin"]["u"], s["lin"]["moment"][which], *which) for s in runs[1:]]
        X_exact = float(exact0["moment"][which])
    else:
        i, c = which
        d = [s["u"][i, c] for s in runs]
        dl = [s["lin"]["u"][i, c] for s in runs]
        X_exact = float(exact0["reaction"][i, c])
    X = (d[0] - d[1]) / d[2]
    X_lin = (dl[0] - dl[1]) / dl[2]
    M0, M1, M2 = (s["moment"] for s in runs)
    resid = float(np.abs(M0 - (M1 + X * M2)).max() / max(np.abs(M0).max(), 1e-300))
    where = ((sup0, rel, F, 1.0), (sup1, rel1, F, 1.0), (sup1, rel1, unit * X, X))
    stages = [FrameStage(index=k, name=STAGE_NAMES[k], rods=np.arange(model.n_rods), support=s_, loads=f_,
                         N=s["N"], R=s["reaction"], x=model.x0 + s["u"][:, :2], x0=model.x0, delta=float(dk),
                         factor=float(fac), steps=int(s["steps"]), moment=s["moment"], shear=s["shear"],
                         theta=s["u"][:, 2], release=rl, pair=which if held is not None and k == 2 else None)
              for k, (s, dk, (s_, rl, f_, fac)) in enumerate(zip(runs, d, where))]
    return FrameForceMethodResult(
        model=model, redundant=redundant, kind=kind, which=which, label=name, X=float(X), X_exact=X_exact,
        relative_error=float(abs(X - X_exact) / max(abs(X_exact), 1e-300)), superposition_residual=resid,
        stages=stages, exact_N=np.asarray(exact0["N"], float), X_stages_exact=float(X_lin),
        exact_moment=np.asarray(exact0["moment"], float))
