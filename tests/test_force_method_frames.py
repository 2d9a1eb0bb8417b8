"""The force method on frames (engine/lessons/force_method_frame.py): the propped cantilever with
either redundant, the clamp's moment or the prop's reaction, against the closed forms 3PL/16 and
5P/16 and the frame solve of the whole frame."""
import json

import numpy as np
import pytest

from engine.analysis import frame_statics
from engine.lessons.force_method import ForceMethodError
from engine.lessons.force_method_frame import force_method
from engine.model.model import build_model
from tests.conftest import load, scene_path
from tools import cli

P, L = 4.0e4, 6.0          # scenes/propped_cantilever.yaml: 40 kN at mid-span of a 6 m beam


@pytest.fixture(scope="module")
def propped():
    return build_model(load("propped_cantilever.yaml"))


@pytest.mark.parametrize("redundant", ["support:A.rz", "support:B.y"])
def test_propped_cantilever_either_redundant_gives_3PL_over_16(propped, redundant):
    m = propped
    res = force_method(m, redundant)
    full = frame_statics.solve(m)
    closed = 3 * P * L / 16 if redundant.endswith("rz") else 5 * P / 16
    assert res.X_exact == pytest.approx(closed, rel=1e-9)
    assert res.X_stages_exact == pytest.approx(closed, rel=1e-9)     # the frame solve's own stages
    # the engine's stages: the tolerance of the truss force method (tests/test_force_method.py)
    assert res.X == pytest.approx(closed, rel=2e-4)
    assert res.superposition_residual <= 1e-3
    s0, s1, s2 = res.stages
    # the clamp moment 3PL/16 (counter-clockwise on the first beam's start) in the drawn stages,
    # M0 = M1 + X·M2, and against the frame solve of the whole frame
    M_sum = s1.moment_drawn + s2.moment_drawn
    assert M_sum[0, 0] == pytest.approx(3 * P * L / 16, rel=2e-4)
    assert np.abs(s0.moment - full["moment"]).max() <= 1e-4 * np.abs(full["moment"]).max()
    i, c = res.which
    assert s0.support[i, c] and not s1.support[i, c] and not s2.support[i, c]
    assert s0.delta == 0.0 and s1.delta * s2.delta < 0
    js = res.to_json()
    assert js["unit"] == ("N m" if c == 2 else "N")
    assert js["stages"]["0"]["moments"]["AC"][0] == pytest.approx(3 * P * L / 16, rel=2e-4)
    assert len(js["stages"]["0"]["reactions"]["A"]) == 3


def test_bad_frame_redundants_are_one_line(propped, tmp_path, capsys):
    with pytest.raises(ForceMethodError, match="not restrained"):
        force_method(propped, "support:B.x")
    with pytest.raises(ForceMethodError, match="a rod redundant takes a truss"):
        force_method(propped, "rod:AC")
    with pytest.raises(ForceMethodError, match="not a redundant"):
        force_method(propped, "support:A.x")       # then nothing holds it along x: a mechanism
    assert cli.main(["force-method", scene_path("propped_cantilever.yaml"), "--redundant", "support:M.q"]) == 2
    assert "expected support:NODE.x|y|rz" in capsys.readouterr().err


def test_cli_writes_the_three_moment_diagrams(tmp_path):
    out, png = tmp_path / "fm.json", tmp_path / "fm.png"
    assert cli.main(["force-method", scene_path("propped_cantilever.yaml"), "--redundant", "support:A.rz",
                     "-o", str(out), "--png", str(png)]) == 0
    res = json.loads(out.read_text())
    assert res["X"] == pytest.approx(45e3, rel=2e-4) and res["unit"] == "N m"
    from PIL import Image
    im = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert im.shape[1] > 2 * im.shape[0]
    # the moment diagram's brown (render/beams_draw.DIAGRAM) in each of the three panels
    from render.beams_draw import DIAGRAM
    brown = (np.abs(im - np.array(DIAGRAM)).sum(axis=2) < 40)
    w = im.shape[1] - 110
    for k in range(3):
        assert brown[:, k * w // 3:(k + 1) * w // 3].sum() > 50


# -- an internal moment: a hinge inserted at a beam's end (hinge:BEAM.start|end) -----------------
EI = 1.756e7               # the scenes' IPE 300 [N m²]
# The engine's X within 10·TARGET_STRAIN (1e-4) of the frame solve: each stage relaxes until the
# residual force is below 1e-10 of its load (frame_stages.run_stage), so what is left is the
# co-rotational law's departure from the linear one at the stage's scale (rotations and strains
# of 1e-5: engine/lessons/frame_stages.py). Measured: 3.6e-9 (propped cantilever), 4.2e-9
# (continuous beam), 6.4e-6 at most on the portal frame (it sways and carries axial forces).
HINGE_REL = 1e-4


def beam_scene(tmp_path=None, fixed=True, edit=None):
    """scenes/propped_cantilever.yaml with its roller at B made a clamp (fixed=True: a fixed–fixed
    beam, P at mid-span: end moments ±PL/8) and `edit(d)` applied; a model, or with tmp_path the
    path of the scene written there (for the CLI)."""
    import yaml
    from engine.model.scene import parse_scene
    with open(scene_path("propped_cantilever.yaml")) as f:
        d = yaml.safe_load(f)
    if fixed:
        d["particles"][4]["support"] = "fixed"
    if edit:
        edit(d)
    if tmp_path is None:
        return build_model(parse_scene(d, "beam.yaml"))
    p = tmp_path / "beam.yaml"
    p.write_text(yaml.safe_dump(d))
    return str(p)


# (the frame, the redundant, its closed form, Δ1 and Δ2 of the base structure's closed forms)
#   fixed–fixed, a hinge at an end: the base is a propped cantilever, whose pinned end turns by
#   PL²/(32EI) under P at mid-span and by ML/(4EI) under a moment M there: X = ∓PL/8;
#   propped cantilever, a hinge at the clamp: the base is simply supported, PL²/(16EI) and
#   ML/(3EI): X = 3PL/16. The clamp's end turns clockwise under the load (Δ1 < 0 at a start),
#   the far end counter-clockwise (Δ1 > 0 at an end).
CLOSED = [
    ("fixed", "hinge:AC.start", P * L / 8, -P * L ** 2 / (32 * EI), L / (4 * EI)),
    ("fixed", "hinge:EB.end", -P * L / 8, P * L ** 2 / (32 * EI), L / (4 * EI)),
    ("fixed", "hinge:EB.B", -P * L / 8, P * L ** 2 / (32 * EI), L / (4 * EI)),
    ("propped", "hinge:AC.start", 3 * P * L / 16, -P * L ** 2 / (16 * EI), L / (3 * EI)),
    ("propped", "hinge:AC.A", 3 * P * L / 16, -P * L ** 2 / (16 * EI), L / (3 * EI)),
]


@pytest.mark.parametrize("frame, redundant, closed, d1, d2", CLOSED)
def test_hinge_redundant_gives_the_end_moment(propped, frame, redundant, closed, d1, d2):
    m = beam_scene() if frame == "fixed" else propped
    res = force_method(m, redundant)
    full = frame_statics.solve(m)
    r, e = res.which
    assert res.kind == "hinge" and res.label == f"{m.rod_ids[r]}.{('start', 'end')[e]}"
    assert res.X_exact == pytest.approx(closed, rel=1e-9)
    assert full["moment"][r, e] == pytest.approx(closed, rel=1e-9)      # the frame solve agrees
    assert res.X_stages_exact == pytest.approx(closed, rel=1e-9)
    assert res.X == pytest.approx(closed, rel=HINGE_REL)
    assert res.X == pytest.approx(res.X_exact, rel=HINGE_REL)
    # Δ0 = 0 (the uncut end turns with its joint), Δ1 and Δ2 the base structure's closed forms
    s0, s1, s2 = res.stages
    assert s0.delta == 0.0
    assert s1.delta == pytest.approx(d1, rel=HINGE_REL) and s2.delta == pytest.approx(d2, rel=HINGE_REL)
    # stage 1 carries no moment at the hinge, stage 2 the unit pair's +1 on the beam's end
    assert s1.moment[r, e] == 0.0 and s2.moment[r, e] == 1.0
    assert s1.release[r, e] and not s0.release[r, e]
    # superposition on every beam end, and stage 0 against the frame solve of the whole frame
    M_sum = s1.moment + res.X * s2.moment
    top = np.abs(s0.moment).max()
    assert np.abs(s0.moment - M_sum).max() <= 1e-5 * top
    assert res.superposition_residual <= 1e-5
    assert np.abs(s0.moment - full["moment"]).max() <= HINGE_REL * top
    # the clamp takes the joint's side of the pair where its only beam is hinged: reaction +1
    h = m.rod_nodes[r, e]
    assert s2.R[h, 2] == pytest.approx(1.0, abs=1e-6)
    js = res.to_json()
    assert (js["kind"], js["label"], js["unit"]) == ("hinge", res.label, "N m")
    assert js["delta_units"] == ["rad", "rad", "rad/(N m)"]
    assert js["X"] == pytest.approx(closed, rel=HINGE_REL)


@pytest.mark.parametrize("scene, redundant, closed", [
    # the joint turns once the end is released (the other span's beam holds it): the pair's −1
    # acts on the joint. Two 5 m spans, P = 40 kN at each mid-span: M_B = 3PL/16.
    ("continuous_beam.yaml", "hinge:BM2.start", 3 * 4.0e4 * 5.0 / 16),
    ("continuous_beam.yaml", "hinge:M1B.end", -3 * 4.0e4 * 5.0 / 16),
    ("portal_frame.yaml", "hinge:BM.start", None),        # a knee: the frame solve only
    ("portal_frame.yaml", "hinge:DC.end", None),
])
def test_hinge_redundant_at_a_joint_that_turns(scene, redundant, closed):
    m = build_model(load(scene))
    res = force_method(m, redundant)
    if closed is not None:
        assert res.X_exact == pytest.approx(closed, rel=1e-9)
    assert res.X_stages_exact == pytest.approx(res.X_exact, rel=1e-9)
    assert res.X == pytest.approx(res.X_exact, rel=HINGE_REL)
    assert res.superposition_residual <= 1e-4
    s2 = res.stages[2]
    h = m.rod_nodes[res.which]
    # the joint's side of the pair, −1 × X, is a load on the joint itself
    assert s2.loads[h, 2] == pytest.approx(-res.X, rel=1e-12)


def _error_lines(capsys):
    """The CLI's stderr lines, less the 'superposition holds only in the linear range' warning
    (the scene's load has a ramp)."""
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return [ln for ln in err.strip().splitlines() if not ln.startswith("fpm: warning:")]


def _released(rod, ends):
    return lambda d: next(r for r in d["rods"] if r["id"] == rod).update(release=ends)


def _tie(d):       # a truss rod beside the beams
    d["particles"].append({"id": "T", "pos": [3.0, 2.0], "support": ["x", "y"]})
    d["rods"].append({"id": "MT", "nodes": ["M", "T"], "EA": 1.0e8})


@pytest.mark.parametrize("edit, redundant, message", [
    (_released("CM", ["start"]), "hinge:CM.start", "released already"),
    (_released("CM", ["start"]), "hinge:CM.end", "hinged at both ends"),
    (_tie, "hinge:MT.start", "is a truss rod"),
    (None, "hinge:XY.start", "no rod 'XY'"),
    (None, "hinge:AC.middle", "expected hinge:AC.start|end"),
    (None, "hinge:AC", "expected hinge:BEAM.start|end"),
    (None, "pin:AC.start", "hinge:BEAM.start|end"),
])
def test_bad_hinge_redundants_are_one_line(tmp_path, capsys, edit, redundant, message):
    with pytest.raises(ForceMethodError, match=message):
        force_method(beam_scene(edit=edit), redundant)
    assert cli.main(["force-method", beam_scene(tmp_path, edit=edit), "--redundant", redundant]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and message in lines[0], lines


@pytest.mark.parametrize("scene, redundant, message", [
    ("cantilever.yaml", "hinge:AB.start", "leaves the frame a mechanism"),        # the clamp's only beam
    ("propped_cantilever.yaml", "hinge:EB.end", "nothing else holds B's rotation"),  # at the roller
])
def test_a_hinge_that_is_no_redundant_is_one_line(capsys, scene, redundant, message):
    with pytest.raises(ForceMethodError, match=message):
        force_method(build_model(load(scene)), redundant)
    assert cli.main(["force-method", scene_path(scene), "--redundant", redundant]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and message in lines[0], lines


def test_cli_hinge_redundant_json_and_figure(tmp_path):
    out, png = tmp_path / "fm.json", tmp_path / "fm.png"
    assert cli.main(["force-method", beam_scene(tmp_path), "--redundant", "hinge:EB.end",
                     "-o", str(out), "--png", str(png)]) == 0
    res = json.loads(out.read_text())
    assert (res["redundant"], res["kind"], res["label"], res["unit"]) == ("hinge:EB.end", "hinge", "EB.end", "N m")
    assert res["X"] == pytest.approx(-P * L / 8, rel=HINGE_REL)
    assert res["stages"]["2"]["moments"]["EB"][1] == 1.0
    from PIL import Image
    im = np.asarray(Image.open(png).convert("RGB")).astype(int)
    from render.beams_draw import DIAGRAM, LOAD_ARC
    w = im.shape[1] - 110
    brown = (np.abs(im - np.array(DIAGRAM)).sum(axis=2) < 40)
    green = (np.abs(im - np.array(LOAD_ARC)).sum(axis=2) < 40)
    for k in range(3):
        assert brown[:, k * w // 3:(k + 1) * w // 3].sum() > 50
    # the pair's green arcs in stage 2 at the hinge (the right end; stage 2 draws no load arrows)
    right = green[:, 2 * w // 3 + (w // 3) // 2:w]
    assert right.sum() > 100


def test_stage_2_draws_the_pair_and_the_hinge():
    """The picture of stage 2 (tools/force_method_cmd.three_panels' way): two green arcs with
    their arrowheads about the hinge's joint, the hinge's open circle beside it, and |X| once
    besides the diagram's own value (both asked for)."""
    from engine.model.effects import infer_effects
    from render.animation import FrameRenderer, make_view
    from render.beams_draw import HINGE_FILL, LOAD_ARC
    scene = load("propped_cantilever.yaml")
    m = build_model(scene)
    res = force_method(m, "hinge:AC.start")
    s2 = res.stages[2]
    m2 = s2.frame_model(m)
    state, derived = s2.frame_state()
    assert derived["moment_pairs"] == [(0, 0, res.X)]
    view = make_view(scene, m2, size=(800, 500))
    r = FrameRenderer(m2, view, infer_effects(m2), "software")
    r.image(state, derived, 1.0)
    fr = r.last_frame
    green = [q for q in fr.rods if q[2] == LOAD_ARC]
    assert len(green) == 2 * (8 + 2)          # two arcs of 8 pieces, two strokes of a head each
    hinge = [c for c in fr.discs if c[2] == HINGE_FILL]
    assert len(hinge) == 1
    A, node_r = np.asarray(fr.nodes[0][0]), fr.nodes[0][1]        # A's dot (the first particle)
    # the circle beside A's dot, not under it (it is drawn first), and near it
    gap = float(np.hypot(*(hinge[0][0] - A)))
    assert node_r + hinge[0][1] <= gap <= node_r + hinge[0][1] + 3
    # each arc about A; the first, over the beam, turns counter-clockwise on the screen (X > 0 on
    # the beam's end), the second, over the joint, clockwise (y down: a counter-clockwise turn
    # has a negative cross product)
    assert res.X > 0
    for k, sign in ((0, -1), (1, +1)):
        arc = green[k * 10:k * 10 + 8]
        radii = [np.hypot(*(np.asarray(q[0]) - A)) for q in arc]
        assert max(radii) - min(radii) < 1.0
        turn = 0.0
        for q in arc:
            (ax, ay), (bx, by) = np.asarray(q[0]) - A, np.asarray(q[1]) - A
            turn += ax * by - ay * bx
        assert np.sign(turn) == sign
    assert len(fr.keep_clear) == 2                # the labels keep off both arcs
    asked = [q[2] for q in fr.rod_labels]     # (requests: the overlay places what has room)
    assert sum(t == "45.0 kN·m" for t in asked) == 2     # the diagram's value at A and the pair's
