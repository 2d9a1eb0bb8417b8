"""The adapted force method (docs/files.md) and influence lines (docs/files.md) on a space truss: a tripod
with a fourth leg (m + r − 3j = 4 + 12 − 15 = 1), against the 3D direct-stiffness solution."""
import numpy as np
import pytest

from engine.analysis import statics
from engine.lessons.force_method import ForceMethodError, force_method
from engine.lessons.influence import influence
from engine.model.model import build_model
from engine.model.scene import load_scene

# the shipped tripod's legs, a fourth (stiffer) leg to an uneven foot E, a sideways pull on D:
# nothing symmetric, so no force is a guess
FOUR_LEGS = """
format: fpm-scene/1
name: Tripod with a fourth leg
dimension: 3
simulation: {dt: auto, duration: 3.0, stop: equilibrium, tolerance: 1.0e-7}
materials:
  tube: {EA: 1.54e8, damping: 2.0e3, mass_per_length: 5.75}
particles:
  - {id: A, pos: [1.5, 0.0, 0.0], support: [x, y, z]}
  - {id: B, pos: [-0.75, 1.299, 0.0], support: [x, y, z]}
  - {id: C, pos: [-0.75, -1.299, 0.0], support: [x, y, z]}
  - {id: E, pos: [0.6, -1.1, 0.2], support: [x, y, z]}
  - {id: D, pos: [0.1, 0.05, 3.0], mass: 5.0}
rods:
  - {id: AD, nodes: [A, D], material: tube}
  - {id: BD, nodes: [B, D], material: tube}
  - {id: CD, nodes: [C, D], material: tube}
  - {id: ED, nodes: [E, D], EA: 2.6e8, mass_per_length: 9.0}
loads:
  - {node: D, force: [2.0e3, 0.7e3, -20.0e3]}
"""


@pytest.fixture(scope="module")
def four_legs(tmp_path_factory):
    p = tmp_path_factory.mktemp("fm3d") / "four_legs.yaml"
    p.write_text(FOUR_LEGS)
    return str(p), build_model(load_scene(str(p)))


@pytest.fixture(scope="module")
def ed(four_legs):
    return force_method(four_legs[1], "rod:ED")


def _load(m):
    F = np.zeros((m.n_particles, 3))
    F[m.particle_ids.index("D")] = [2.0e3, 0.7e3, -20.0e3]
    return F


def test_rod_redundant_against_direct_stiffness(four_legs, ed):
    _, m = four_legs
    res = ed
    exact = statics.solve(m, F=_load(m))
    r = m.rod_ids.index("ED")
    assert res.X_exact == pytest.approx(exact["N"][r], rel=1e-12) and abs(res.X_exact) > 1e3
    assert res.X == pytest.approx(res.X_exact, rel=2e-4)          # the 2D test's tolerance
    assert res.superposition_residual <= 1e-3
    # stage 1 is the determinate tripod: its forces are the direct-stiffness ones without ED
    js = res.to_json()
    base = statics.solve(m, F=_load(m), rods=[k for k in range(4) if k != r])
    N1 = np.array([js["stages"]["1"]["rods"][k] for k in m.rod_ids])
    assert np.abs(N1 - base["N"]).max() <= 1e-4 * np.abs(base["N"]).max()
    # reactions: three components; stage 0's sum to minus the load
    R0 = np.array(list(js["stages"]["0"]["reactions"].values()))
    assert R0.shape == (4, 3)
    assert np.abs(R0.sum(axis=0) + _load(m).sum(axis=0)).max() <= 1e-4 * 20e3


def test_support_redundant_z(four_legs):
    """E.z released: E slides vertically, ED carries nothing; X is E's vertical reaction."""
    _, m = four_legs
    res = force_method(m, "support:E.z")
    e = m.particle_ids.index("E")
    exact = statics.solve(m, F=_load(m))
    assert res.which == (e, 2) and res.label == "E.z"
    assert res.X_exact == pytest.approx(exact["reaction"][e, 2], rel=1e-12) and abs(res.X_exact) > 1e3
    assert res.X == pytest.approx(res.X_exact, rel=2e-4)
    assert res.superposition_residual <= 1e-3
    with pytest.raises(ForceMethodError, match=r"support:NODE\.x\|y\|z"):
        force_method(m, "support:E.w")


def test_influence_engine_values_3d(four_legs):
    """A unit downward (−z) load from foot A up leg AD to D: the engine's line on direct stiffness's."""
    _, m = four_legs
    res = influence(m, "ED", ["A", "D"])
    ex, eng = np.array(res["exact"]), np.array(res["values"])
    # at D: the direct-stiffness force of ED under a unit −z load there
    F = np.zeros((m.n_particles, 3))
    F[m.particle_ids.index("D"), 2] = -1.0
    # (dense statics.solve adds the round-off pre-strain EA·(|d| − L0)/L0 ~ 1e-8 N of the
    # rest lengths; the influence solve has none)
    assert ex[-1] == pytest.approx(statics.solve(m, F=F)["N"][m.rod_ids.index("ED")], abs=1e-7)
    assert ex[0] == 0.0 and eng[0] == 0.0                       # on a support: nothing strains
    assert np.abs(eng - ex).max() <= 5e-3 * np.abs(ex).max()    # the 2D test's tolerance


def test_three_panels_3d(four_legs, ed, tmp_path):
    """The three-panel figure through the scene's 3D camera (what `fpm force-method --png` draws)."""
    from engine.model.scene import load_scene
    from tools.force_method_cmd import three_panels
    path, m = four_legs
    png = tmp_path / "fm.png"
    drawn = three_panels(load_scene(path), m, ed, str(png))
    assert drawn["text"] == "Δ0 = Δ1 + X·Δ2"
    js = ed.to_json()
    assert js["stages"]["2"]["rods"]["ED"] == 1.0 and len(js["stages"]["0"]["reactions"]["E"]) == 3
    from PIL import Image
    im = np.asarray(Image.open(png).convert("L"))
    assert im.shape[1] > 2 * im.shape[0]
    for k in range(3):               # each panel draws something (not a blank panel)
        assert (im[40:-100, k * 560:(k + 1) * 560] < 200).mean() > 0.003
