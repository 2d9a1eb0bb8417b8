"""Linear-range engine runs (influence lines, force-method stages) settle on a slender truss:
20 panels of 1 m, 1 m deep (span/depth 20). With viscous rod damping alone (~20% critical at
the rod frequency) its lowest bending mode was damped ~1e-3 of critical: `fpm influence` gave
up after 200 s of simulated time. The stages now run in the static mode (kinetic damping)."""
import time

import numpy as np
import pytest

from engine.analysis import statics
from engine.lessons.force_method import ForceMethodError, force_method
from engine.lessons.influence import influence
from engine.model.model import build_model
from engine.model.scene import parse_scene

PANELS = 20


def slender(extra_diagonal=False):
    """Pratt-like girder: chords b/t, verticals v, diagonals d (L_i–U_i+1); L0 pinned, L20 a
    roller; 1 kN down at mid-span. `extra_diagonal`: U9–L10 too (one redundant rod, 'x9')."""
    parts, rods = [], []
    for i in range(PANELS + 1):
        low = {"id": f"L{i}", "pos": [float(i), 0.0]}
        if i in (0, PANELS):
            low["support"] = ["x", "y"] if i == 0 else ["y"]
        parts += [low, {"id": f"U{i}", "pos": [float(i), 1.0]}]
        rods.append({"id": f"v{i}", "nodes": [f"L{i}", f"U{i}"], "material": "s"})
    for i in range(PANELS):
        rods += [{"id": f"b{i}", "nodes": [f"L{i}", f"L{i + 1}"], "material": "s"},
                 {"id": f"t{i}", "nodes": [f"U{i}", f"U{i + 1}"], "material": "s"},
                 {"id": f"d{i}", "nodes": [f"L{i}", f"U{i + 1}"], "material": "s"}]
    if extra_diagonal:
        rods.append({"id": "x9", "nodes": ["U9", "L10"], "material": "s"})
    doc = {"format": "fpm-scene/1", "name": "slender truss",
           "materials": {"s": {"EA": 1e8, "mass_per_length": 10.0, "damping": 1e3}},
           "particles": parts, "rods": rods,
           "loads": [{"node": f"L{PANELS // 2}", "force": [0.0, -1000.0]}]}
    return build_model(parse_scene(doc))


def test_influence_settles_on_a_slender_truss():
    m = slender()
    t = time.perf_counter()
    res = influence(m, "d10", ["L9", "L10"])
    wall = time.perf_counter() - t
    r = m.rod_ids.index("d10")
    peak = np.abs(res["exact"]).max()
    assert peak > 0.5          # the diagonal next to mid-span carries most of the shear
    # the exact line against the dense direct-stiffness solver, and the engine against both
    for p, (s, a) in enumerate([(0, 0.0), (0, 0.5), (0, 1.0)]):
        F = np.zeros((m.n_particles, 2))
        F[m.particle_ids.index("L9"), 1] -= 1.0 - a
        F[m.particle_ids.index("L10"), 1] -= a
        assert statics.solve(m, F=F)["N"][r] == pytest.approx(res["exact"][p], abs=1e-9)
    assert np.abs(np.array(res["values"]) - res["exact"]).max() <= 5e-3 * peak
    assert res["max_error_of_peak"] <= 5e-3
    assert wall < 30.0, wall     # ~3 s here (compile included); it ran 200 s of simulated time and failed


def test_force_method_settles_on_a_slender_truss():
    m = slender(extra_diagonal=True)
    res = force_method(m, "rod:x9")
    F = np.zeros((m.n_particles, 2))
    F[m.particle_ids.index("L10"), 1] = -1000.0
    exact = statics.solve(m, F=F)
    assert res.X_exact == pytest.approx(exact["N"][m.rod_ids.index("x9")], rel=1e-12)
    peak = np.abs(exact["N"]).max()
    assert abs(res.X_exact) > 0.05 * peak     # a real redundant, not a zero-force rod
    assert abs(res.X - res.X_exact) <= 5e-3 * peak
    assert res.superposition_residual <= 1e-3


def test_a_stage_that_does_not_converge_says_so(monkeypatch):
    # no partial answer and one line naming the run, not a traceback (relaxation.NotConverged)
    from engine.lessons import force_method as fm
    from engine.run.relaxation import NotConverged

    def stuck(sim, st):
        raise NotConverged("static relaxation did not converge: increment 1/1 ...")
    monkeypatch.setattr(fm, "run", stuck)
    with pytest.raises(ForceMethodError, match="^a stage did not reach equilibrium: static relaxation"):
        fm.run_to_equilibrium(None, None, "a stage", ForceMethodError)
