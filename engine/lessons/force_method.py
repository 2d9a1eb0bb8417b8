"""The adapted force method of the paper (section 3.2, eq. 10), on simulated displacements.

Stage 0: the original structure under the load. Stage 1: the base structure (the redundant
released: the rod removed, or the support component freed) under the load. Stage 2: the base
structure under the unit action: for a rod, the pair of forces a unit tension exerts on its end
particles (+e on the first, −e on the second); for a support component, a unit force along
+x/+y (+z in 3D). Each stage runs the engine to static equilibrium in the linear range (its loads scaled so
the largest strain is about 1e-5, results scaled back), in the engine's static mode (dynamic
relaxation with kinetic damping): it settles a slender truss as fast as a stiff one. Δ is the rod's elongation (change of
distance between its end particles) or the support component's displacement. Then
    Δ0 = Δ1 + X·Δ2   →   X = (Δ0 − Δ1) / Δ2,
and superposition N0 = N1 + X·N2 is checked. `X_exact` is the direct-stiffness value.
Loads act at their full value (ramps and schedules at factor 1); gravity is left out.
Planar and spatial alike: every vector has the model's `dim` components (a support redundant
names x, y or z in 3D), and a rod's length is `model.row_norm` (np.hypot in 2D, bit for bit).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.analysis import statics
from engine.model.effects import infer_effects
from engine.model.model import State, row_norm
from engine.run.relaxation import NotConverged
from engine.run.runner import RunSettings, make_simulation, run
from engine.model.subset import rod_subset

TARGET_STRAIN = 1e-5
FORMAT = "fpm-force-method/1"


class ForceMethodError(ValueError):
    """A redundant that cannot be used (one line, for the user)."""


def parse_redundant(model, text):
    """'rod:CD' → ("rod", r); 'support:D.x' → ("support", (i, c)); c in x, y (z in 3D)."""
    if getattr(model, "beams", None) is not None:    # a frame: engine/lessons/force_method_frame.py
        raise ForceMethodError("this is the trusses' force method: a scene with beams (type: beam) takes "
                               "engine.lessons.force_method_frame")
    axes = _axes(model)
    choice = "|".join(axes)
    kind, _, name = text.partition(":")
    if kind == "rod":
        if name not in model.rod_ids:
            raise ForceMethodError(f"--redundant {text}: no rod '{name}' in the scene")
        return "rod", model.rod_ids.index(name)
    if kind == "support":
        node, _, comp = name.rpartition(".")
        if node not in model.particle_ids or comp not in axes:
            raise ForceMethodError(f"--redundant {text}: expected support:NODE.{choice}")
        i, c = model.particle_ids.index(node), axes.index(comp)
        if not model.support[i, c]:
            raise ForceMethodError(f"--redundant {text}: {node}.{comp} is not restrained, so it is no redundant")
        return "support", (i, c)
    raise ForceMethodError(f"--redundant {text}: expected rod:ID or support:NODE.{choice}")


def _axes(model):
    """The component names of the model's vectors: 'xy' or 'xyz'."""
    return "xyz"[:model.x0.shape[1]]


def _length(d):
    """|d| of one vector (2 or 3 components)."""
    return float(row_norm(np.asarray(d, float)[None, :])[0])


def _release(model, kind, which):
    """The base structure: the same particles (and masses), the redundant released."""
    if kind == "rod":
        keep = np.array([r for r in range(model.n_rods) if r != which], int)
        return model, keep, model.support
    sup = model.support.copy()
    sup[which] = False
    return model, np.arange(model.n_rods), sup


def unit_action(model, kind, which):
    """The nodal forces [N] of a unit redundant, (n_particles, dim): a unit tension in rod `which`
    (kind "rod") or a unit force on the released support component `which` = (particle, axis)."""
    F = np.zeros(model.x0.shape)
    if kind == "rod":
        i, j = model.rod_nodes[which]
        d = model.x0[j] - model.x0[i]
        e = d / _length(d)
        F[i] += e            # a unit tension pulls its end particles towards each other
        F[j] -= e
    else:
        i, c = which
        F[i, c] = 1.0
    return F


def _delta(model, kind, which, x):
    if kind == "rod":
        i, j = model.rod_nodes[which]
        return _length(x[j] - x[i]) - _length(model.x0[j] - model.x0[i])
    i, c = which
    return float(x[i, c] - model.x0[i, c])


def _stage_model(model, rods, support, F):
    """A model for one stage: the chosen rods, supports and constant nodal loads F (no gravity),
    elastic (no yield, no buckling), with dynamic-relaxation damping where the scene has none;
    the particle masses of the whole structure."""
    sel = np.asarray(rods, int)
    nodes = np.flatnonzero(np.any(F != 0, axis=1))
    kept = rod_subset(model, sel)
    m = np.maximum(model.mass, 1e-12)
    mpair = 0.5 * (m[kept["rod_nodes"][:, 0]] + m[kept["rod_nodes"][:, 1]])
    c_dr = 0.4 * np.sqrt(kept["EA"] / kept["rest_length"] * mpair)          # ζ ≈ 0.2 per rod–mass pair
    kept.update(yield_tension=np.full(len(sel), np.inf), yield_compression=np.full(len(sel), np.inf),
                damping=np.maximum(kept["damping"], c_dr), euler_load=None)
    return model.with_changes(
        **kept, support=support,
        load_node=nodes.astype(np.int32), load_force=F[nodes],
        load_ramp=np.zeros(len(nodes)), load_sched_start=np.full(len(nodes), -1, np.int32),
        load_sched_len=np.zeros(len(nodes), np.int32), sched_t=np.zeros(0), sched_f=np.zeros(0),
        gravity=np.zeros(model.x0.shape[1]))


def not_settled(what, out, duration=None):
    """One line for a linear-range run that did not settle: why, without an empty '(completed: )'."""
    if out.status == "diverged":
        return f"{what} diverged: {out.message}"
    return (f"{what} did not reach equilibrium" + (f" in {duration:g} s of simulated time" if duration else "")
            + (f": {out.message}" if out.message else ""))


def stage_settings(stage_model, tolerance=1e-10):
    """The settings of a linear-range stage run: the engine's static mode (dynamic relaxation,
    kinetic damping, engine/run/relaxation.py), one load increment (elastic). Viscous damping
    only at the rod frequency left the lowest bending mode of a slender truss damped ~1e-3
    of critical: a 20-panel truss did not settle in 200 s of simulated time."""
    return RunSettings(dt=1.0, integrator="verlet", precision="f64", duration=1.0,
                       stop_equilibrium=True, tolerance=tolerance,
                       effects=infer_effects(stage_model) - {"damping"}, mode="static")


def run_to_equilibrium(sim, st, what, error):
    """Run a stage simulation; `error(message)` for one that does not reach equilibrium."""
    try:
        out = run(sim, st)
    except NotConverged as e:
        raise error(f"{what} did not reach equilibrium: {e}")
    if out.status != "equilibrium":
        raise error(not_settled(what, out))
    return out


def _run_stage(model, rods, support, F, tolerance=1e-10, shared=None):
    """Scale F so the linear peak strain is TARGET_STRAIN, run to equilibrium, scale back.
    `shared`: {"capacity": …} for the three stages of one method: the first stage compiles a
    simulation of that capacity (kept there as "sim"), the others upload into it (building
    the kernels, not running them, was most of a small truss's time: 3 × ~1.2 s)."""
    lin = statics.solve(model, F=F, rods=rods, support=support)
    strain = np.abs(lin["N"][rods] / model.EA[rods]) if len(rods) else np.zeros(1)
    peak = float(strain.max()) if strain.size else 0.0
    k = TARGET_STRAIN / peak if peak > 0 else 1.0
    sm = _stage_model(model, rods, support, F * k)
    st = stage_settings(sm, tolerance)
    if shared is None:
        sim = make_simulation(sm, st)
    else:
        sim = make_simulation(sm, st, capacity=shared["capacity"], reuse=shared.get("sim"))
        shared["sim"] = sim
    out = run_to_equilibrium(sim, st, "a stage", ForceMethodError)
    N = np.zeros(model.n_rods)
    N[rods] = out.derived["rod_force"] / k
    R = np.where(support, out.derived["reaction"], 0.0) / k
    x = model.x0 + (out.state.x - model.x0) / k
    return {"N": N, "R": R, "x": x, "x_small": out.state.x, "steps": out.steps, "scale": k, "lin": lin}


@dataclass(frozen=True, eq=False)
class Stage:
    """One stage of the method, as reported and as drawn.

    `N`, `R`, `x` are the run's results scaled back to the stage's own load (stage 2: per unit
    X, the unit pair standing in for a released rod: N2 = 1 there); `factor` is what the stage is
    drawn at (1, 1, X), so that N0 = N1 + N2 holds on the drawn stages."""
    index: int              # 0 original, 1 base + load, 2 base + unit action
    name: str
    rods: np.ndarray        # the rods present, indices into the model's rods
    support: np.ndarray     # (particle_count, dim) bool, the restraints present
    loads: np.ndarray       # (particle_count, dim) [N], the nodal loads acting as drawn (stage 2: unit × X)
    N: np.ndarray           # (rod_count,) [N], 0 on absent rods
    R: np.ndarray           # (particle_count, dim) [N], zero on free components
    x: np.ndarray           # (particle_count, dim) [m]
    x0: np.ndarray          # (particle_count, dim) [m], the model's rest positions
    delta: float            # Δ of the redundant [m] (stage 2: [m/N])
    factor: float
    steps: int              # steps of the run to equilibrium

    @property
    def x_drawn(self):
        """Positions at the drawn loading [m]."""
        return self.x0 + (self.x - self.x0) * self.factor

    @property
    def N_drawn(self):
        return self.N * self.factor

    @property
    def R_drawn(self):
        return self.R * self.factor

    def frame_model(self, model):
        """The stage as a Model to draw: its rods, supports and drawn loads, elastic."""
        return _stage_model(model, self.rods, self.support, self.loads)

    def frame_state(self):
        """(State, derived) of the drawn stage, the pair `render.frame.build_frame` takes."""
        x = self.x_drawn
        return (State(x, np.zeros_like(x), np.zeros(len(self.rods)), 0.0),
                {"rod_force": self.N_drawn[self.rods], "reaction": self.R_drawn})


@dataclass(frozen=True, eq=False)
class ForceMethodResult:
    """What `force_method` finds: X, its direct-stiffness value, the three stages, the check."""
    model: object
    redundant: str          # as given: 'rod:CD', 'support:D.x'
    kind: str               # "rod" | "support"; on a frame also "hinge" (force_method_frame)
    which: object           # rod index, or (particle index, component)
    label: str              # 'CD', 'D.x'
    X: float
    X_exact: float
    relative_error: float
    superposition_residual: float
    stages: list            # [Stage 0, Stage 1, Stage 2]
    exact_N: np.ndarray     # (rod_count,) [N], direct stiffness on the original structure

    @property
    def delta(self):
        """(Δ0, Δ1, Δ2)."""
        return tuple(s.delta for s in self.stages)

    def to_json(self) -> dict:
        """The force-method file (docs/files.md)."""
        model = self.model
        sup_nodes = np.flatnonzero(model.support.any(axis=1))

        def stage_json(s):
            return {"rods": {rid: float(s.N[r]) for r, rid in enumerate(model.rod_ids)},
                    "reactions": {model.particle_ids[i]: [float(v) for v in s.R[i]] for i in sup_nodes}}
        return {
            "format": FORMAT, "scene": model.name, "redundant": self.redundant, "X": self.X, "X_exact": self.X_exact,
            "relative_error": self.relative_error,
            "delta": {str(k): d for k, d in enumerate(self.delta)},
            "stages": {str(k): stage_json(s) for k, s in enumerate(self.stages)},
            "superposition_residual": self.superposition_residual,
            "exact": {"rods": {rid: float(self.exact_N[r]) for r, rid in enumerate(model.rod_ids)}},
        }


STAGE_NAMES = ("original structure", "base structure under the load", "base structure under the unit action")


def redundant_label(model, kind, which):
    return model.rod_ids[which] if kind == "rod" else f"{model.particle_ids[which[0]]}.{_axes(model)[which[1]]}"


def force_method(model, redundant: str) -> ForceMethodResult:
    kind, which = parse_redundant(model, redundant)
    if model.n_loads == 0 or not np.any(model.load_force):
        raise ForceMethodError("the scene has no loads: the force method needs a loaded structure")
    all_rods = np.arange(model.n_rods)
    try:
        exact0 = statics.solve(model, F=model.nodal_loads(), support=model.support)
    except statics.Mechanism as e:
        raise ForceMethodError(f"the original structure is already a mechanism ({statics.describe_mode(model, e.mode)}): "
                               "nothing is redundant")
    _, base_rods, base_sup = _release(model, kind, which)
    label = redundant_label(model, kind, which)
    try:
        statics.solve(model, F=model.nodal_loads(), rods=base_rods, support=base_sup)
    except statics.Mechanism as e:
        raise ForceMethodError(f"releasing {label} leaves the structure {statics.describe_mode(model, e.mode)}: "
                               "it is not a redundant; choose another rod or support component")
    if not np.any(np.where(base_sup, 0.0, unit_action(model, kind, which))):
        # a rod between two supports that hold it along its axis: its unit action moves nothing
        raise ForceMethodError(f"{label} joins supports that hold both its ends along it: its unit action "
                               "moves nothing (Δ2 = 0), so the force method cannot find X; "
                               "choose another rod or support component")
    F, unit = model.nodal_loads(), unit_action(model, kind, which)
    loaded = max(int(np.any(F != 0, axis=1).sum()), int(np.any(unit != 0, axis=1).sum()))
    shared = {"capacity": {"particles": model.n_particles, "rods": model.n_rods, "loads": loaded}}
    runs = (_run_stage(model, all_rods, model.support, F, shared=shared),
            _run_stage(model, base_rods, base_sup, F, shared=shared),
            _run_stage(model, base_rods, base_sup, unit, shared=shared))
    X_exact = float(exact0["N"][which]) if kind == "rod" else float(exact0["reaction"][which])
    return assemble(model, redundant, runs, X_exact, exact0["N"])


def assemble(model, redundant, runs, X_exact, exact_N) -> ForceMethodResult:
    """The result from the three stage runs (each {"N", "R", "x", "x_small", "scale", "steps"}:
    forces, reactions and positions scaled back to the stage's load, the small-strain positions
    and the scale of the run): X from Δ0 = Δ1 + X·Δ2, and the superposition check."""
    kind, which = parse_redundant(model, redundant)
    _, base_rods, base_sup = _release(model, kind, which)
    s0, s1, s2 = runs
    # Δ measured in the small-strain state, then scaled back (measuring it on the scaled-back
    # positions would add the geometric second-order term u²/2L, ≈ 0.6% on the square)
    d0, d1, d2 = (_delta(model, kind, which, s["x_small"]) / s["scale"] for s in (s0, s1, s2))
    X = (d0 - d1) / d2
    if kind == "rod":
        s2["N"][which] = 1.0            # the unit pair stands in for the rod: N2 = 1 there
    # superposition on the rod forces: N0 = N1 + X·N2
    N0, N1, N2 = s0["N"], s1["N"], s2["N"]
    resid = float(np.abs(N0 - (N1 + X * N2)).max() / max(np.abs(N0).max(), 1e-300))
    where = ((np.arange(model.n_rods), model.support, model.nodal_loads(), 1.0),
             (base_rods, base_sup, model.nodal_loads(), 1.0),
             (base_rods, base_sup, unit_action(model, kind, which) * X, X))
    stages = [Stage(index=k, name=STAGE_NAMES[k], rods=np.asarray(rods, int), support=sup, loads=F,
                    N=s["N"], R=s["R"], x=s["x"], x0=model.x0, delta=d, factor=float(f),
                    steps=int(s.get("steps", 0)))
              for k, (s, d, (rods, sup, F, f)) in enumerate(zip(runs, (d0, d1, d2), where))]
    return ForceMethodResult(
        model=model, redundant=redundant, kind=kind, which=which, label=redundant_label(model, kind, which),
        X=float(X), X_exact=float(X_exact), relative_error=float(abs(X - X_exact) / max(abs(X_exact), 1e-300)),
        superposition_residual=resid, stages=stages, exact_N=np.asarray(exact_N, float))


