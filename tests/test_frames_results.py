"""Frames across the tools: the structure check, the result file, dt: auto at the bending limit,
the lecture scenes against their closed forms, the pictures, and the refusals."""
import json

import numpy as np
import pytest
import yaml

from engine.analysis import frame_statics
from engine.analysis.check import check_structure
from engine.model.effects import infer_effects
from engine.model.model import build_model
from engine.core.plan import choose_plan
from engine.run.result import build_result
from engine.model.scene import parse_scene
from tests.conftest import load, simulate
from tests.test_frames_engine import PORTAL


def portal(edit=None):
    d = yaml.safe_load(PORTAL)
    d["particles"][4]["support"] = "fixed"
    if edit:
        edit(d)
    return build_model(parse_scene(d, "p.yaml"))


@pytest.mark.parametrize("edit, degree, count", [
    (None, 3, 0),                                                           # fixed bases
    (lambda d: [p.update(support=["x", "y"]) for p in (d["particles"][0], d["particles"][4])], 1, 0),
    (lambda d: [p.update(support=["x", "y"]) for p in (d["particles"][0], d["particles"][4])]
     + [d["rods"][1].update(release=["end"])], 0, 0),                      # three hinges
    (lambda d: [p.update(support=["x", "y"]) for p in (d["particles"][0], d["particles"][4])]
     + [d["rods"][1].update(release=["end"]), d["rods"][2].update(release=["end"])], -1, 1),
])
def test_frame_check_counts_rotations_and_releases(edit, degree, count):
    c = check_structure(portal(edit))
    assert (c.indeterminacy, c.count) == (degree, count), c.message
    assert c.stable == (count == 0)


def test_plastic_hinges_make_the_mechanism():
    m = portal()
    h = np.zeros((m.n_rods, 2), bool)
    for rid, end in (("AB", 0), ("BM", 1), ("DC", 0)):
        h[m.rod_ids.index(rid), end] = True
    assert check_structure(m, hinges=h).count == 0        # three hinges: still degree 0
    h[m.rod_ids.index("MC"), 1] = True                    # the fourth: the combined mechanism
    c = check_structure(m, hinges=h)
    assert c.count == 1 and c.mechanisms[0].kind == "internal"


def test_propped_cantilever_scene_result_file():
    # 3PL/16 at the clamp, 5P/16 at the prop, nothing at the prop's end of the beam
    m, st, out = simulate("propped_cantilever.yaml")
    assert out.status == "equilibrium", out.message
    res = json.loads(json.dumps(build_result(m, st, out, m.name)))
    P, L = 4e4, 6.0
    A, B = res["particles"]["A"], res["particles"]["B"]
    assert len(A["reaction"]) == 3 and len(B["reaction"]) == 2
    assert A["reaction"][2] == pytest.approx(3 * P * L / 16, rel=1e-3)
    assert B["reaction"][1] == pytest.approx(5 * P / 16, rel=1e-3)
    assert res["rods"]["AC"]["moment"][0] == pytest.approx(3 * P * L / 16, rel=1e-3)
    assert res["rods"]["EB"]["moment"][1] == pytest.approx(0, abs=1e-3 * P * L)
    assert res["rods"]["CM"]["moment"][1] == pytest.approx(5 * P * L / 32, rel=1e-3)   # under the load
    assert res["rods"]["AC"]["hinge"] == [False, False]
    assert res["rods"]["AC"]["shear"] == pytest.approx(11 * P / 16, rel=1e-3)
    assert A["rotation"] == 0.0 and B["rotation"] > 0     # the prop's end turns counter-clockwise
    assert res["warnings"] == []


def test_continuous_beam_scene_hogs_3PL_16_over_the_middle_support():
    m, st, out = simulate("continuous_beam.yaml")
    assert out.status == "equilibrium", out.message
    P, L = 4e4, 5.0
    M = out.derived["moment"]
    assert M[m.rod_ids.index("M1B"), 1] == pytest.approx(-3 * P * L / 16, rel=1e-3)   # clockwise on the beam's end
    R = out.derived["reaction"][:, 1]
    assert R[[0, 2, 4]] == pytest.approx([5 * P / 16, 22 * P / 16, 5 * P / 16], rel=1e-3)


def test_auto_dt_covers_the_rotational_mode():
    # a short, slender-in-axial beam: its ends' rotation is the fastest mode (96EI/(mL³) per
    # unit J against 2EA/(mL) axially: 4.8× here); undamped, 0.97 of the bound stays bounded,
    # 1.05 of it blows up
    from engine.analysis.frame_statics import omega_max
    from engine.core.simulation import Simulation
    from engine.run.stability import critical_dt
    doc = {"format": "fpm-scene/1", "materials": {"b": {"type": "beam", "EA": 1e6, "EI": 1e5, "mass_per_length": 10}},
           "particles": [{"id": "A", "pos": [0, 0], "support": "fixed"}, {"id": "B", "pos": [1, 0]},
                         {"id": "C", "pos": [2, 0]}],
           "rods": [{"id": "AB", "nodes": ["A", "B"], "material": "b"}, {"id": "BC", "nodes": ["B", "C"], "material": "b"}],
           "loads": [{"node": "C", "force": [0, -1e3], "moment": 50.0}]}
    m = build_model(parse_scene(doc, "b.yaml"))
    w, dof = omega_max(m)
    assert dof % 3 == 2                                     # a rotation sets it
    dt = critical_dt(m).dt
    assert dt == pytest.approx(2.0 / w, rel=1e-12)
    energies, work = {}, {}
    for f in (0.97, 1.05):
        sim = Simulation(m, dt=f * dt)
        sim.advance(2000)
        e = sim.measure()
        energies[f], work[f] = e["kinetic"] + e["strain"], e["work_loads"]
    # stable: no damping, so the energy stays the work done (within the integrator's error)
    assert energies[0.97] == pytest.approx(work[0.97], rel=0.05)
    assert not np.isfinite(energies[1.05]) or energies[1.05] > 1e6 * energies[0.97]


def test_parallel_layouts_refuse_frames():
    m = portal()
    with pytest.raises(ValueError, match="fused layout"):
        choose_plan(m, infer_effects(m), layout="gather")


def test_influence_and_force_method_on_frames_refuse_what_they_do_not_have():
    # (tests/test_influence_frames.py and test_force_method_frames.py test what they do)
    from engine.lessons.force_method import ForceMethodError
    from engine.lessons.force_method_frame import parse_redundant
    from engine.lessons.influence import InfluenceError, influence
    m = portal()
    line = influence(m, "AB", ["B", "M", "C"], engine=False)          # the axial force, as on trusses
    assert len(line["exact"]) == 5 and "quantity" not in line
    with pytest.raises(InfluenceError, match="name the end"):
        influence(m, "AB", ["B", "M", "C"], quantity="moment", engine=False)
    assert parse_redundant(m, "support:A.rz") == ("support", (0, 2))
    with pytest.raises(ForceMethodError, match="takes a truss"):
        parse_redundant(m, "rod:AB")


def test_pictures_draw_the_moment_diagram_curves_and_hinges():
    from render.animation import FrameRenderer
    from render.beams_draw import DIAGRAM, HINGE_FILL
    from render.animation import make_view
    scene = load("portal_frame.yaml")
    m = build_model(scene)
    lin = frame_statics.solve(m)
    st = m.state()
    st.x = m.x0 + lin["u"][:, :2]
    st.rot["theta"] = lin["u"][:, 2]
    hinge = np.zeros((m.n_rods, 2), bool)
    hinge[m.rod_ids.index("BM"), 1] = True
    derived = {"rod_force": lin["N"], "reaction": lin["reaction"][:, :2], "moment": lin["moment"], "hinge": hinge}
    view = make_view(scene, m, size=(800, 500))
    r = FrameRenderer(m, view, infer_effects(m), "software")
    im = np.asarray(r.image(st, derived, 1.0))
    fr = r.last_frame
    assert (np.abs(im.astype(int) - DIAGRAM).sum(axis=2) < 30).sum() > 200      # the diagram is drawn
    beams = m.beams.is_beam.sum()
    assert len([q for q in fr.rods if q[2] == DIAGRAM]) >= beams * 16             # 16 pieces each
    assert any(c[2] == HINGE_FILL for c in fr.discs)                             # the hinge at M
    texts = [t for _, t in fr.labels]
    assert any(t.endswith("kN·m") for t in texts)
    # the values shown are the solve's end moments, as magnitudes
    top = max(abs(float(t.split()[0])) for t in texts if t.endswith("kN·m"))
    assert top == pytest.approx(np.abs(lin["moment"]).max() / 1e3, rel=1e-2)


def test_fpm_check_on_a_frame(tmp_path, capsys):
    from tests.conftest import scene_path
    from tools.cli import main
    out = tmp_path / "c.json"
    assert main(["check", scene_path("portal_frame.yaml"), "-o", str(out)]) == 0
    c = json.loads(out.read_text())
    assert (c["joints"], c["rods"], c["restraints"], c["indeterminacy"], c["stable"]) == (5, 4, 6, 3, True)
    # a hinge in the girder and pinned bases: a mechanism, its mode with rotations
    d = yaml.safe_load(open(scene_path("portal_frame.yaml")))
    for p in d["particles"]:
        if "support" in p:
            p["support"] = ["x", "y"]
    d["rods"][1]["release"] = ["end"]
    d["rods"][2]["release"] = ["end"]
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["check", str(f), "-o", str(out)]) == 0
    c = json.loads(out.read_text())
    assert c["stable"] is False and c["indeterminacy"] == -1 and len(c["mechanisms"]) == 1
    mode = c["mechanisms"][0]["mode"]
    assert len(mode["B"]) == 3 and max(abs(v) for p in mode.values() for v in p[:2]) == pytest.approx(1.0)
