"""Buckling (docs/numerics.md, docs/scene-format.md, docs/files.md): a rod with EI has the compression limit min(Fy_c, π²EI/(k·L0)²);
on it the result says `buckled`, not `yielded`."""
import math

import numpy as np
import pytest

from engine.model.model import build_model
from engine.model.model import buckled, yielded
from engine.model.scene import SceneError
from engine.core.pool import acquire      # a kept, compiled Simulation re-filled (engine/core/pool.py)
from tests.test_effects import scene

EI, L, EA = 1.0e4, 1.0, 1.0e8
P_E = math.pi ** 2 * EI / L ** 2          # 98.7 kN, pinned–pinned (k = 1)


def strut_and_spring(k=None, fyc=None, P=None, ramp=0.3):
    """A pinned–pinned strut A–B (length L, EI) and an elastic tie B–C (EA/2) in line; B is held
    in y and pushed towards A by a load rising linearly to P over `ramp` s. The strut takes 2/3 of
    the load while elastic; once it buckles it carries P_E and the tie takes the rest."""
    strut = {"id": "S", "nodes": ["A", "B"], "EA": EA, "EI": EI, "damping": 2.0e4}
    if k is not None:
        strut["buckling_k"] = k
    if fyc is not None:
        strut["yield_compression"] = fyc
    return scene(particles=[{"id": "A", "pos": [0, 0], "support": "pin"},
                            {"id": "B", "pos": [L, 0], "mass": 10.0, "support": ["y"]},
                            {"id": "C", "pos": [2 * L, 0], "support": "pin"}],
                 rods=[strut, {"id": "T", "nodes": ["B", "C"], "EA": EA / 2, "damping": 1.0e4}],
                 loads=[{"node": "B", "force": [-P, 0], "ramp": ramp}])


def run_strut(k=None, fyc=None, limit=P_E):
    P = 3.0 * limit                          # the strut alone would carry 2 P_E elastically
    m = build_model(strut_and_spring(k=k, fyc=fyc, P=P))
    sim = acquire(m, dt=1e-4)
    assert "plasticity" in sim.effects        # EI alone calls for the compression limit
    forces = []
    for _ in range(40):                      # 0.4 s: the ramp (0.3 s) and 0.1 s at full load
        sim.advance(100)
        forces.append((sim.t, *sim.derived()["rod_force"]))
    return m, np.array(forces), P


@pytest.mark.parametrize("k,factor", [(None, 1.0), (0.5, 4.0)])
def test_strut_plateaus_at_the_euler_load(k, factor):
    """Elastic: N = −(2/3)·P(t); then the plateau −π²EI/(kL)² (k = 0.5: four times P_E)."""
    m, hist, P = run_strut(k=k, limit=factor * P_E)
    assert m.euler_load[0] == pytest.approx(factor * P_E, rel=1e-12)
    t, N = hist[:, 0], hist[:, 1]
    load = P * np.minimum(t / 0.3, 1.0)
    early = (2 / 3) * load < 0.6 * factor * P_E
    # the damping forces C·u̇ (u̇ = Ṗ/K) take ≈ 0.2% of P_E from the elastic force while it rises
    assert N[early] == pytest.approx(-(2 / 3) * load[early], rel=1e-2, abs=3e-3 * factor * P_E)
    plateau = N[load > 2.0 * factor * P_E]
    assert len(plateau) >= 10
    assert np.abs(plateau / (-factor * P_E) - 1).max() <= 5e-3
    # while the load still rises the strut flows on its limit: buckled, not yielded
    rising = hist[(load > 2.0 * factor * P_E) & (t < 0.29)]
    assert len(rising) >= 3
    for row in rising:
        assert list(buckled(m, row[1:])) == [True, False] and not yielded(m, row[1:]).any()
    assert N.min() >= -factor * P_E * (1 + 5e-3)          # never beyond the Euler load


def test_yield_below_euler_load_is_yield_not_buckling():
    """With Fy_c < P_E the compression limit is Fy_c: the rod yields and is not buckled."""
    fy = 0.5 * P_E
    m, hist, P = run_strut(fyc=fy, limit=fy)
    assert m.yield_compression[0] == fy
    N = hist[28, 1:]                        # t = 0.29 s, the load still rising
    assert N[0] == pytest.approx(-fy, rel=1e-6)
    assert list(yielded(m, N)) == [True, False] and not buckled(m, N).any()


def test_scene_keys_from_materials_and_rods():
    sc = scene(materials={"slender": {"EA": "2.0e8", "EI": "5e3", "buckling_k": 0.7}},
               particles=[{"id": "A", "pos": [0, 0], "support": "pin"}, {"id": "B", "pos": [2, 0], "mass": 1}],
               rods=[{"id": "R", "nodes": ["A", "B"], "material": "slender", "yield_compression": 1e9},
                     {"id": "Q", "nodes": ["A", "B"], "material": "slender", "buckling_k": 2}])
    m = build_model(sc)
    assert m.euler_load == pytest.approx([math.pi ** 2 * 5e3 / (0.7 * 2) ** 2, math.pi ** 2 * 5e3 / 16])
    assert m.yield_compression == pytest.approx(m.euler_load)   # the Euler load governs both
    assert list(m.buckling_governs) == [True, True]
    for bad, msg in [({"EI": 0}, "rods[0].EI: must be positive"),
                     ({"buckling_k": -1}, "rods[0].buckling_k: must be positive"),
                     ({"EI": "stiff"}, "rods[0].EI: expected a number")]:
        rod = {"id": "R", "nodes": ["A", "B"], "EA": 1e8}
        rod.update(bad)
        with pytest.raises(SceneError, match=msg.replace("[", r"\[").replace("]", r"\]")):
            scene(particles=[{"id": "A", "pos": [0, 0]}, {"id": "B", "pos": [1, 0]}], rods=[rod])


def test_slender_diagonal_buckles_before_any_rod_yields():
    """scenes/buckling_lesson.yaml, its load raised faster (0 → 300 kN in 0.6 s) and stopped at
    0.3 s (150 kN): past AC's buckling load (141.3 kN, exact event-to-event) and below BD's
    yield (237.3 kN). The result says AC buckled, not yielded, carrying its Euler load, and no
    other rod is on a limit."""
    from engine.analysis.collapse import event_to_event
    from engine.run.result import build_result
    from tests.conftest import load, simulate
    sc = load("buckling_lesson.yaml")
    m = build_model(sc)
    e2e = event_to_event(m)
    assert e2e["order"] == [["AC"], ["BD"]]
    assert e2e["events"][1]["lambda"] * 300e3 == pytest.approx(141.3e3, rel=1e-3)
    m = m.with_changes(load_ramp=np.array([0.6]))      # still ~300 periods of the square (2 ms)
    m, st, out = simulate(sc, model=m, duration=0.3)
    rods = build_result(m, st, out, sc.name)["rods"]
    ac = m.rod_ids.index("AC")
    assert rods["AC"]["buckled"] and not rods["AC"]["yielded"]
    assert rods["AC"]["force"] == pytest.approx(-m.euler_load[ac], rel=5e-3)
    assert m.euler_load[ac] < 0.6 * 215e3
    assert not any(r["yielded"] or r["buckled"] for k, r in rods.items() if k != "AC")


def test_buckled_rod_is_drawn_with_its_own_halo():
    """The frame marks a buckled rod (cyan halo, code 3) apart from a yielded one (orange), and
    the legend says so. A state drawn with AC on its Euler load and CD on its yield force."""
    from render.frame import BUCKLE_HALO, YIELD_HALO, Camera, View, build_frame, view_bounds
    from render.software import draw_geometry
    from tests.conftest import load
    m = build_model(load("buckling_lesson.yaml"))
    ac, cd = m.rod_ids.index("AC"), m.rod_ids.index("CD")
    F = np.zeros(m.n_rods)
    F[ac], F[cd] = -m.euler_load[ac], 215e3
    lo, hi = view_bounds(m)
    cam = Camera.fit(lo, hi, 400, 300)
    fr = build_frame(m, m.state(), {"rod_force": F, "reaction": np.zeros((m.n_particles, 2))}, View(),
                     cam, 256e3, 0.0, yielded=yielded(m, F), buckled=buckled(m, F))
    assert [r[4] for r in fr.rods] == [3 if k == ac else 2 if k == cd else 0 for k in range(m.n_rods)]
    assert "cyan halo buckled" in fr.legend
    im = np.asarray(draw_geometry(fr)).reshape(-1, 3).astype(int)
    for colour in (BUCKLE_HALO, YIELD_HALO):
        assert (np.abs(im - colour).max(axis=1) < 10).sum() > 50, colour
