"""The window's predict mode (see docs/exercises.md): before running, a student selects a rod
and sets its predicted force with a slider (sign and value, tension positive). Once the
structure is at rest under its full loads the panel grades the prediction against the engine's
force there — the rule of `fpm exercise check` (engine/lessons/exercise.py), the tolerance floor being
the largest rod force of the structure — and shows the worked step for that rod
(engine/lessons/exercise_worked.py). `Prediction` is the logic (tested without a window);
`predict_panel` its imgui lines, called from the rod's selection panel."""
from __future__ import annotations

import math

import numpy as np

from engine.lessons import exercise as ex
from engine.analysis import statics
from render.window.state import AT_REST, REST_SAMPLES

SLIDER_LABEL = "predicted N kN"


class Prediction:
    """A predicted rod force, graded once at rest."""

    def __init__(self):
        self.rod = None           # rod index, or None
        self.value_kn = 0.0       # the prediction [kN]
        self.result = None        # dict once graded
        self._rest, self._key, self._graded_t = [], None, None

    def editable(self, s) -> bool:
        """Before running: paused at t = 0 (a prediction is set before the answer is seen)."""
        return not s.running and s.sim.t == 0.0

    def set(self, s, rod, value_kn):
        if self.editable(s):
            self.rod, self.value_kn, self.result = int(rod), float(value_kn), None
            self._rest = []

    def clear(self):
        self.rod, self.result, self._rest = None, None, []

    def range_kn(self, model) -> float:
        """The slider's reach: twice the largest linear rod force, rounded up (100 kN without one)."""
        try:
            top = float(np.abs(statics.solve(model)["N"]).max()) / ex.KN
        except statics.Mechanism:
            top = 0.0
        if not top > 0:
            return 100.0
        step = 10 ** math.floor(math.log10(2 * top))
        return float(math.ceil(2 * top / step) * step)

    def update(self, s):
        """Call once a frame: grades the prediction at the third sample at rest in a row."""
        if self.rod is None:
            return
        key = id(s.model)
        if key != self._key or (self._graded_t is not None and s.sim.t < self._graded_t):
            self._key, self._rest, self._graded_t = key, [], None    # an edit, or a reset
            self.result = None
        if self.result is not None or s.sim.t == 0.0 or self.rod >= s.model.n_rods:
            return
        m, e = s.model, s.sim.measure()
        if not np.allclose(m.external_force(s.sim.t), m.external_force(math.inf), rtol=1e-12, atol=0):
            self._rest = []
            return
        still = e["kinetic"] <= AT_REST * e["strain"] and e["strain"] > 0
        if not still:
            self._rest = []
            return
        if s.sim.t not in self._rest:
            self._rest = (self._rest + [s.sim.t])[-REST_SAMPLES:]
        if len(self._rest) == REST_SAMPLES:
            self.result = self.grade(s)
            self._graded_t = s.sim.t
            s.log.append(("prediction", {"rod": m.rod_ids[self.rod], "predicted_kN": self.value_kn,
                                         "engine_kN": self.result["engine"], "correct": self.result["correct"]}))

    def grade(self, s) -> dict:
        m = s.model
        N = s.sim.derived()["rod_force"]
        engine = float(N[self.rod]) / ex.KN
        floor = float(np.abs(N).max()) / ex.KN
        ok = ex.is_close(self.value_kn, engine, floor)
        out = {"correct": bool(ok), "engine": engine, "exact": None, "feedback": "", "lines": []}
        try:
            sol = _solution(m)
        except statics.Mechanism:
            sol = None
        if sol is not None:
            out["exact"] = float(sol.N[self.rod]) / ex.KN
            q = {"id": "q", "kind": "rod_force", "rod": m.rod_ids[self.rod], "unit": "kN"}
            if not ok:
                out["feedback"] = ex.Hints(sol, [q], {"q": engine}).number(q, self.value_kn, engine, floor)
            try:
                from engine.lessons.exercise_worked import worked_rod
                w = worked_rod(sol, m.rod_ids[self.rod])
                out["lines"] = [f"worked step ({w.method}):"] + w.lines
            except (AssertionError, ValueError, np.linalg.LinAlgError) as exc:
                out["lines"] = [f"no worked step: {exc}"]
        return out


def _solution(m):
    """The linear solution of the window's model under its full loads (gravity included), as
    an exercise Solution."""
    from engine.analysis.check import check_structure
    F = m.external_force(math.inf)
    s = statics.solve(m, F=F)
    return ex.Solution(m, check_structure(m), F, s["N"], s["reaction"], None)


def predict_panel(gui, app, k):
    """The predict lines of rod k's selection panel."""
    p = getattr(app, "prediction", None)
    if p is None:
        p = app.prediction = Prediction()
    s = app.s
    p.update(s)
    on = gui.checkbox("predict its force before running", p.rod == k)
    if not on:
        if p.rod == k:
            p.clear()
        return
    if p.rod != k:
        if not p.editable(s):
            gui.text("  (reset to t = 0 and pause to predict)")
            return
        p.set(s, k, 0.0)
    if p.editable(s):
        reach = p.range_kn(s.model)
        v = gui.slider_float(SLIDER_LABEL, p.value_kn, -reach, reach)
        if abs(v - p.value_kn) > 1e-6 * max(1.0, abs(p.value_kn)):
            p.set(s, k, v)
        gui.text(f"  {p.value_kn:+.2f} kN ({'tension' if p.value_kn > 0 else 'compression' if p.value_kn < 0 else 'zero'});"
                 " tension +; run: graded at rest")
        return
    if p.result is None:
        gui.text(f"  your prediction {p.value_kn:+.2f} kN: graded once at rest")
        return
    r = p.result
    mark = "right" if r["correct"] else "wrong"
    exact = f", exact linear {r['exact']:+.2f}" if r["exact"] is not None else ""
    import textwrap
    head = f"prediction {p.value_kn:+.2f} kN: {mark} (engine at rest {r['engine']:+.2f}{exact} kN)"
    for line in textwrap.wrap(head, 52):
        gui.text("  " + line, color=(0.3, 0.9, 0.3) if r["correct"] else (1.0, 0.45, 0.35))
    for line in textwrap.wrap(r["feedback"], 52) + [w for ln in r["lines"] for w in textwrap.wrap(ln, 52)]:
        gui.text("  " + line)
