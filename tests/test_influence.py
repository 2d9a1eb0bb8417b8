"""Influence lines (docs/files.md) of the Pratt bridge: engine runs against the direct-stiffness
solution and the textbook closed forms."""
import math
import os

import numpy as np
import pytest

from engine.analysis import statics
from engine.lessons.influence import influence
from engine.model.model import build_model
from tests.conftest import SCENES, load

PATH = ["L0", "L1", "L2", "L3", "L4"]


@pytest.fixture(scope="module")
def pratt():
    m = build_model(load("pratt_bridge.yaml"))
    # one set of engine runs gives every rod's line (9 positions, 7 runs: the ends load supports)
    return m, influence(m, "U1L2", PATH, envelope=True)


def closed_form(rod, x):
    """Method of sections, span 16 m, depth 4 m, panels of 4 m; load 1 N down at x."""
    RL = (16.0 - x) / 16.0          # left reaction
    if rod == "U1L2":               # diagonal of panel 2: its vertical component carries the shear
        if x <= 4:
            return math.sqrt(2) * (RL - 1.0)
        return math.sqrt(2) * RL if x >= 8 else None
    if rod == "L1L2":               # moment about U1 (x = 4) over the depth
        M = RL * 4.0 - max(0.0, 4.0 - x)
        return M / 4.0
    if rod == "L1U1":               # hanger: carries the load at L1 only
        return max(0.0, 1.0 - abs(x - 4.0) / 4.0)


@pytest.mark.parametrize("rod", ["L1L2", "U1L2", "L1U1", "U1U2"])
def test_engine_lines_against_direct_stiffness(pratt, rod):
    m, res = pratt
    r = m.rod_ids.index(rod)
    eng, ex = res["_engine_all"][:, r], res["_exact_all"][:, r]
    peak = np.abs(ex).max()
    assert peak > 0.2
    assert np.abs(eng - ex).max() <= 5e-3 * peak
    # the sparse exact line against the dense direct-stiffness solver, position by position
    for p, (x, F) in enumerate(zip(res["positions"], _loads(m, res))):
        assert statics.solve(m, F=F)["N"][r] == pytest.approx(ex[p], abs=1e-9)


def _loads(m, res):
    from engine.lessons.influence import sample, unit_loads
    path = [m.particle_ids.index(n) for n in PATH]
    _, seg, frac = sample(m, path)
    return unit_loads(m, path, seg, frac)


def test_textbook_shapes(pratt):
    m, res = pratt
    x = np.array(res["positions"])
    assert list(x) == [0, 2, 4, 6, 8, 10, 12, 14, 16]      # path particles and midpoints
    for rod in ("L1L2", "L1U1"):
        got = res["_exact_all"][:, m.rod_ids.index(rod)]
        assert got == pytest.approx([closed_form(rod, v) for v in x], abs=1e-9)
    d = res["_engine_all"][:, m.rod_ids.index("U1L2")]
    # diagonal: −x√2/16 left of L1, (16 − x)√2/16 right of L2, and the sign change inside the
    # panel L1–L2 (straight between its panel points: zero at x = 4 + 4·0.3536/(0.3536+0.7071))
    for k in (0, 1, 2, 4, 5, 6, 7, 8):
        assert d[k] == pytest.approx(closed_form("U1L2", x[k]), abs=5e-3 * 0.7071)
    assert d[2] < 0 < d[4] and d[3] > 0
    signs = np.sign(np.round(d, 6))
    changes = [k for k in range(len(d) - 1) if signs[k] * signs[k + 1] < 0]
    assert changes == [2]          # between x = 4 and x = 6: inside panel L1-L2, nowhere else
    assert res["values"] == pytest.approx(list(d))


def test_envelope(pratt):
    m, res = pratt
    env = res["envelope"]
    assert set(env) == set(m.rod_ids)
    assert env["U1L2"]["max_exact"] == pytest.approx(math.sqrt(2) / 2, rel=1e-9)
    assert env["U1L2"]["min_exact"] == pytest.approx(-math.sqrt(2) / 4, rel=1e-9)
    assert env["U1U2"]["max"] <= 1e-6 and env["U1U2"]["min"] == pytest.approx(-1.0, rel=5e-3)


def test_fpm_influence_bad_input_and_exact_output(tmp_path, capsys):
    from tools import cli
    scene = os.path.join(SCENES, "pratt_bridge.yaml")
    assert cli.main(["influence", scene, "--rod", "XX", "--path", "L0,L1"]) == 2
    assert "no rod 'XX'" in capsys.readouterr().err
    assert cli.main(["influence", scene, "--rod", "U1L2", "--path", "L0,Q"]) == 2
    assert "no particle 'Q'" in capsys.readouterr().err
    # docs/files.md: every path particle and the segment midpoints; --samples 1 dropped the midpoints
    assert cli.main(["influence", scene, "--rod", "U1L2", "--path", "L0,L1", "--samples", "1"]) == 2
    assert "--samples: expected 2..50" in capsys.readouterr().err
    assert cli.main(["influence", scene, "--rod", "U1L2", "--path", "L0,,L1"]) == 2
    assert "--path: item 2 is empty" in capsys.readouterr().err
    long_path = ",".join(["L0", "L1"] * 300)     # 1,199 positions: refused at once, not hours of runs
    assert cli.main(["influence", scene, "--rod", "U1L2", "--path", long_path]) == 2
    assert "1,199 sampled positions" in capsys.readouterr().err
    assert cli.main(["influence", scene, "--rod", "U1L2", "--path", "L0,L1", "-o",
                     str(tmp_path / "missing" / "i.json")]) == 2


def test_every_case_keeps_the_round_off_floor():
    # the bridge 100 m from the origin: one ulp of position is a rod-force noise above
    # tolerance × load; the first case got the floor, the later cases did not ("did not reach
    # equilibrium (completed: )" for a Warren bridge's path L1,L2)
    m = build_model(load("pratt_bridge.yaml"))
    m = m.with_changes(x0=m.x0 + [100.0, 0.0])
    res = influence(m, "U1L2", ["L1", "L2", "L3"])
    assert res["max_error_of_peak"] < 1e-3


def test_a_run_that_does_not_settle_says_why():
    # it said "did not reach equilibrium (completed: )"
    from types import SimpleNamespace
    from engine.lessons.force_method import not_settled
    msg = not_settled("an engine run", SimpleNamespace(status="completed", message=""), 200.0)
    assert "(completed: )" not in msg and msg == "an engine run did not reach equilibrium in 200 s of simulated time"
    msg = not_settled("a stage", SimpleNamespace(status="diverged", message="non-finite state"), 200.0)
    assert msg == "a stage diverged: non-finite state"


def test_progress_every_tenth_when_piped():
    import io
    from tools.influence_cmd import position_progress
    now = [0.0]
    out = io.StringIO()
    show = position_progress("fpm influence x.yaml", out, clock=lambda: now[0])
    show(1, 200)                     # under QUIET_SECONDS: a short run stays quiet
    for done in range(2, 201):
        now[0] = done * 0.1
        show(done, 200)
    lines = out.getvalue().splitlines()
    assert len(lines) == 10 and lines[0] == "fpm influence x.yaml: 20/200 positions (10%)"
    assert lines[-1] == "fpm influence x.yaml: 200/200 positions (100%)"
    # a fast run prints nothing
    out = io.StringIO()
    show = position_progress("fpm influence x.yaml", out, clock=lambda: 0.0)
    for done in range(1, 201):
        show(done, 200)
    assert out.getvalue() == ""
