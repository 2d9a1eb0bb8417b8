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
