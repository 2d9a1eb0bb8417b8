"""The adapted force method (docs/files.md) on the hyperstatic square against direct stiffness."""
import json

import numpy as np
import pytest

from engine.analysis import statics
from engine.lessons.force_method import ForceMethodError, force_method
from engine.model.model import build_model
from tests.conftest import load, scene_path
from tools import cli


@pytest.fixture(scope="module")
def square():
    return build_model(load("hyperstatic_square.yaml"))


def test_rod_redundant_cd(square):
    res = force_method(square, "rod:CD")
    exact = statics.solve(square, F=np.array([[0, 0], [0, 0], [260e3, 0], [0, 0]], float))
    cd = square.rod_ids.index("CD")
    assert res.X_exact == pytest.approx(exact["N"][cd], rel=1e-12)
    # the stages run to a residual of 1e-10 of the load at strains ~1e-5: X to ~1e-4
    assert res.X == pytest.approx(res.X_exact, rel=2e-4)
    assert res.superposition_residual <= 1e-3
    base = statics.solve(square, F=np.array([[0, 0], [0, 0], [260e3, 0], [0, 0]], float),
                         rods=[r for r in range(6) if r != cd])
    js = res.to_json()
    N1 = np.array([js["stages"]["1"]["rods"][r] for r in square.rod_ids])
    assert np.abs(N1 - base["N"]).max() <= 1e-4 * np.abs(base["N"]).max()
    assert js["stages"]["1"]["rods"]["CD"] == 0.0 and js["stages"]["2"]["rods"]["CD"] == 1.0
    assert res.delta[2] < 0 and js["delta"]["2"] == res.delta[2]    # a unit tension pair pulls C and D together
    # the drawn stages: stage 2 at X × the unit action, so N0 = N1 + N2 on what is drawn
    s0, s1, s2 = res.stages
    assert [s.index for s in res.stages] == [0, 1, 2] and cd not in s1.rods and cd not in s2.rods
    N_sum = s1.N_drawn + s2.N_drawn
    assert np.abs(s0.N_drawn - N_sum).max() <= 1e-3 * np.abs(s0.N_drawn).max()
    assert np.abs(s2.loads).max() == pytest.approx(abs(res.X))


def test_support_redundant(square):
    """D pinned (x and y): D.y is an external redundant; X is its reaction."""
    sup = square.support.copy()
    sup[3] = [True, True]
    m = square.with_changes(support=sup)
    res = force_method(m, "support:D.y")
    exact = statics.solve(m, F=np.array([[0, 0], [0, 0], [260e3, 0], [0, 0]], float))
    assert res.X_exact == pytest.approx(exact["reaction"][3, 1], rel=1e-12)
    assert abs(res.X_exact) > 1e3
    assert res.X == pytest.approx(res.X_exact, rel=2e-4)
    assert res.superposition_residual <= 1e-3
    assert res.kind == "support" and res.which == (3, 1) and res.label == "D.y"
    assert not res.stages[1].support[3, 1] and res.stages[0].support[3, 1]


def test_mechanism_release_is_refused(square, capsys):
    with pytest.raises(ForceMethodError, match="rotate about A"):
        force_method(square, "support:D.x")
    assert cli.main(["force-method", scene_path("hyperstatic_square.yaml"), "--redundant", "support:D.x"]) == 2
    assert "not a redundant" in capsys.readouterr().err
    with pytest.raises(ForceMethodError, match="not restrained"):
        force_method(square, "support:C.x")


def test_cli_writes_json_and_png(tmp_path):
    out, png = tmp_path / "fm.json", tmp_path / "fm.png"
    assert cli.main(["force-method", scene_path("hyperstatic_square.yaml"), "--redundant", "rod:CD",
                     "-o", str(out), "--png", str(png)]) == 0
    res = json.loads(out.read_text())
    assert res["format"] == "fpm-force-method/1" and set(res["stages"]) == {"0", "1", "2"}
    from PIL import Image
    im = Image.open(png)
    assert im.size[0] > 2 * im.size[1] and np.asarray(im.convert("L")).std() > 10


def test_rod_between_two_supports_is_refused(tmp_path, capsys):
    # Δ2 = 0: it ended in a raw ZeroDivisionError (exit 1)
    from engine.model.scene import load_scene
    p = tmp_path / "twopin.yaml"
    p.write_text("format: fpm-scene/1\nname: t\nmaterials: {s: {EA: 1.0e8, mass_per_length: 5}}\n"
                 "particles:\n  - {id: A, pos: [0, 0], support: [x, y]}\n  - {id: B, pos: [2, 0], support: [x, y]}\n"
                 "  - {id: C, pos: [1, 1]}\n"
                 "rods:\n  - {id: AB, nodes: [A, B], material: s}\n  - {id: AC, nodes: [A, C], material: s}\n"
                 "  - {id: BC, nodes: [B, C], material: s}\nloads:\n  - {node: C, force: [0, -1.0e4]}\n")
    model = build_model(load_scene(str(p)))
    with pytest.raises(ForceMethodError, match="moves nothing"):
        force_method(model, "rod:AB")
    with pytest.raises(ForceMethodError, match=r"\(C moves without straining a rod\)"):   # not "C move"
        force_method(model, "rod:AC")
    assert cli.main(["force-method", str(p), "--redundant", "rod:AB", "-o", str(tmp_path / "f.json")]) == 2
    assert "Δ2 = 0" in capsys.readouterr().err and not (tmp_path / "f.json").exists()
