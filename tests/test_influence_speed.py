"""A load crossing at speed against the static influence line (engine/lessons/influence_speed.py,
`fpm influence --speed/--speeds`, docs/dynamics.md)."""
import json

import numpy as np
import pytest

from engine.lessons.influence_speed import crossing, static_line
from engine.model.model import build_model
from tests.conftest import load

pytestmark = pytest.mark.heavy    # loads at speed: several full crossings (make test-heavy)


@pytest.fixture(scope="module")
def pratt():
    m = build_model(load("pratt_bridge.yaml"))
    ids = {p: i for i, p in enumerate(m.particle_ids)}
    return m, [ids[n] for n in ("L0", "L1", "L2", "L3", "L4")], m.rod_ids.index("U1L2")


def test_the_static_line_is_the_influence_line(pratt):
    from engine.lessons.influence import influence
    m, path, r = pratt
    res = influence(m, "U1L2", ["L0", "L1", "L2", "L3", "L4"], engine=False)
    assert np.allclose(static_line(m, path, np.array(res["positions"]), r), res["exact"], rtol=0, atol=1e-12)


def test_at_low_speed_the_history_tends_to_the_influence_line(pratt):
    m, path, r = pratt
    errs = {}
    for v in (1.0, 4.0):
        c = crossing(m, r, path, v)
        assert c["status"] == "completed"
        on = c["position"] <= c["length"]
        errs[v] = np.abs(c["dynamic"][on] - c["static"][on]).max() / abs(c["static_peak"])
        if v == 1.0:
            amp = c["amplification"]
    # the quasi-static error is a lag behind the moving load, first order in V with the rods'
    # viscous damping (measured 8.5e-4, 3.0e-3, 1.5e-2 of the peak at 1, 4, 16 m/s); the
    # amplification at 1 m/s is 1 within the history's sampling of the line's kink at L2
    # (a sample every 1.3 cm of travel, slope 0.09 /m: 6e-4)
    assert errs[1.0] < 1.5e-3
    assert 2.0 < errs[4.0] / errs[1.0] < 6.0
    assert abs(amp - 1.0) < 2e-3


def test_the_command_adds_the_crossings(tmp_path):
    from tools.cli import main
    from tests.conftest import scene_path
    out = tmp_path / "inf.json"
    png = tmp_path / "inf.png"
    assert main(["influence", scene_path("pratt_bridge.yaml"), "--rod", "U1L2", "--path", "L0,L1,L2,L3,L4",
                 "--speeds", "16,32", "-o", str(out), "--png", str(png)]) == 0
    doc = json.loads(out.read_text())
    assert [d["speed"] for d in doc["dynamic"]] == [16.0, 32.0]
    assert all(d["amplification"] > 1.0 for d in doc["dynamic"])
    assert len(doc["dynamic"][0]["positions"]) == len(doc["dynamic"][0]["values"]) > 100
    assert png.stat().st_size > 10_000
    for bad in (["--speed", "0"], ["--speeds", "2,x"], ["--speed", "-3"]):
        assert main(["influence", scene_path("pratt_bridge.yaml"), "--rod", "U1L2", "--path", "L0,L1,L2"] + bad) == 2
