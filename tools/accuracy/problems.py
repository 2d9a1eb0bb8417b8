"""The problems `fpm accuracy` studies: what is run, what is measured, and its reference.

A `Problem` is a model with a start state, a duration (or a run to equilibrium), a quantity read
from the final state and the reference it is compared with. The built-in problems have exact
references (a closed form or the linear direct-stiffness solution); `tools/accuracy/scene.py`
makes one from a user's scene.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from tools.shipped import scene_dir

EFFECTS = frozenset({"rods", "loads", "damping", "plasticity"})   # what the built-in trusses need


@dataclass
class Problem:
    key: str                 # short name (table, CSV)
    title: str               # plain words (chart panel)
    quantity: str            # what is compared, in words
    model: object
    start: object            # engine.model.model.State at t = 0
    duration: float          # [s] (the longest run when it stops at equilibrium)
    stop_equilibrium: bool
    tolerance: float
    limit: float             # stable dt limit [s] (engine/run/stability.py)
    fracs: tuple             # the dt ladder as fractions of the limit, largest first
    measure: object          # (outcome) -> np.ndarray
    reference: np.ndarray = None
    reference_kind: str = ""  # "closed form", "linear solution", "a run at dt = … (not exact)"
    whole_steps: bool = False  # dt = duration / n, so every run ends at the same instant
    note: str = ""           # one plain sentence under the chart panel
    effects: frozenset = field(default=EFFECTS)
    scale: float = None      # the error is |value − reference| / scale (None: max |reference|)

    def dts(self, fracs=None):
        out = []
        for f in fracs or self.fracs:
            dt = f * self.limit
            if self.whole_steps:
                dt = self.duration / math.ceil(self.duration / dt)
            out.append((f, dt))
        return out


def rel_error(value, ref, scale=None):
    """max |value − ref| / scale, scale = max |ref| unless given (the largest error against the
    largest reference value)."""
    value, ref = np.asarray(value, float), np.asarray(ref, float)
    if value.shape != ref.shape or not np.isfinite(value).all():
        return float("nan")
    if scale is None:
        scale = float(np.abs(ref).max()) if ref.size else 0.0
    return float(np.abs(value - ref).max() / (scale if scale > 0 else 1.0))


def _critical(model, effects):
    from engine.run.stability import critical_dt
    return critical_dt(model, effects).dt


def oscillator(periods=40.25):
    """Rod–mass pair, undamped: x(t) = L + A cos ωt, v = −Aω sin ωt. The error after `periods`
    periods is max(|Δx|, |Δv|/ω) / A: it sees a phase error (verlet; euler's positions lag half
    a step, first order) and an amplitude error (taylor2 gains energy every step) alike. At
    40.25 periods the mass passes through its rest position (x − L = 0, speed Aω)."""
    from engine.model.model import build_model
    from engine.model.scene import parse_scene
    k, m, L, A = 1.0e4, 1.0, 1.0, 1.0e-3
    doc = {"format": "fpm-scene/1", "particles": [{"id": "A", "pos": [0, 0], "support": ["x", "y"]},
           {"id": "B", "pos": [L, 0], "mass": m, "support": ["y"]}],
           "rods": [{"id": "AB", "nodes": ["A", "B"], "EA": k * L}]}
    model = build_model(parse_scene(doc, "oscillator.yaml"))
    w = math.sqrt(k / m)
    T = periods * 2 * math.pi / w
    start = model.state()
    start.x[1, 0] = L + A
    return Problem(
        key="oscillator", title=f"rod–mass oscillator: error after {periods:g} periods (undamped)",
        quantity="error of position and velocity / amplitude", model=model, start=start, duration=T,
        stop_equilibrium=False, tolerance=0.0, limit=_critical(model, EFFECTS),
        fracs=(0.9, 0.3, 0.1, 0.03, 0.01, 0.003, 0.001, 0.0003),
        measure=lambda out: np.array([(out.state.x[1, 0] - L) / A, out.state.v[1, 0] / (w * A)]),
        reference=np.array([math.cos(w * T), -math.sin(w * T)]), reference_kind="closed form A cos ωt",
        whole_steps=True, scale=1.0,
        note="taylor2 gains energy every step (no damping here): near the limit it blows up")


def _truss(name, factor, key, title):
    from engine.analysis import statics
    from engine.model.model import build_model
    from engine.model.scene import load_scene
    scene = load_scene(os.path.join(scene_dir(), name))
    model = build_model(scene)
    model = model.with_changes(load_force=model.load_force * factor)
    N = statics.solve(model)["N"]
    return Problem(
        key=key, title=title, quantity="largest rod-force error / largest force", model=model,
        start=model.state(), duration=float(scene.duration), stop_equilibrium=True,
        tolerance=1e-9, limit=_critical(model, EFFECTS), fracs=(0.9, 0.3, 0.1, 0.03),
        measure=lambda out: out.derived["rod_force"], reference=N,
        reference_kind="linear solution (engine/analysis/statics.py)",
        note="smaller steps only cost time: at rest the answer does not depend on dt\n"
             "(what is left in f64 is the linear solution's own small-strain error)")


def two_bar():
    return _truss("two_bar.yaml", 1.0, "two_bar", "two-bar truss: rod forces at equilibrium")


def square():
    # 2.6 kN: strains ~1e-5, so the large-displacement deviation from the linear answer stays
    # below 1e-5 and the error shown is the integrator's
    return _truss("hyperstatic_square.yaml", 0.01, "square",
                  "hyperstatic square: rod forces at equilibrium")


def plastic():
    """Rods 1 (elastic, EA1) and 2 (EA2, yield Fy) in parallel between A (pinned) and B; the load
    at B rises to Pmax in RISE seconds and returns to 0. Exact (quasi-static):
    εp2 = (Pmax − Fy)/EA1 − Fy/EA2. A faster rise leaves more of the dynamic and viscous response
    in the answer (rise 1 s: 1.5e-3 whatever dt; 5 s: 3e-4; 10 s: 1.5e-4)."""
    from engine.model.model import build_model
    from engine.model.scene import parse_scene
    EA1, EA2, Fy, Pmax, RISE = 1e6, 2e6, 1e3, 2e3, 5.0
    doc = {"format": "fpm-scene/1", "particles": [
        {"id": "A", "pos": [0, 0], "support": ["x", "y"]}, {"id": "B", "pos": [1, 0], "mass": 1.0, "support": ["y"]}],
        "rods": [{"id": "R1", "nodes": ["A", "B"], "EA": EA1, "damping": 600.0},
                 {"id": "R2", "nodes": ["A", "B"], "EA": EA2, "yield_tension": Fy, "yield_compression": Fy,
                  "damping": 600.0}],
        "loads": [{"node": "B", "force": [Pmax, 0], "schedule": [[0, 0], [RISE, 1], [2 * RISE, 0], [2 * RISE + 1, 0]]}]}
    model = build_model(parse_scene(doc, "plastic.yaml"))
    exact = (Pmax - Fy) / EA1 - Fy / EA2
    return Problem(
        key="plastic", title="elastic + yielding rod: plastic strain left after unloading",
        quantity="plastic-strain error / exact value", model=model, start=model.state(), duration=2 * RISE + 1,
        stop_equilibrium=False, tolerance=0.0, limit=_critical(model, EFFECTS),
        fracs=(0.9, 0.3, 0.1, 0.03), measure=lambda out: np.array([out.state.eps_p[1]]),
        reference=np.array([exact]), reference_kind="closed form (quasi-static)", whole_steps=True,
        note=f"the flat part is not dt: a load rising in {RISE:g} s is not quite static "
             "(damping and inertia)")


BUILTIN = {"oscillator": oscillator, "two_bar": two_bar, "square": square, "plastic": plastic}
