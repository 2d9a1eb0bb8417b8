"""`fpm run`: the result file, history CSV, --brief, overrides, divergence (exit 3)."""
import csv
import json
import math

import pytest

from tests.conftest import scene_path
from tools import cli


def test_result_schema_and_history(tmp_path):
    out, hist = tmp_path / "r.json", tmp_path / "h.csv"
    assert cli.main(["run", scene_path("hyperstatic_square.yaml"), "-o", str(out), "--history", str(hist)]) == 0
    res = json.loads(out.read_text())
    assert res["format"] == "fpm-result/1" and res["status"] == "equilibrium"
    assert sorted(res["particles"]) == ["A", "B", "C", "D"] and len(res["rods"]) == 6
    assert res["effects"] == ["damping", "loads", "plasticity", "rods"]
    eng = res["engine"]          # how it ran: the layout, the loops of one step (not the launches:
                                 # they count chunks, and a result must not depend on the chunking)
    # the scene stops at equilibrium: the step's last loop counts the steps below the threshold
    assert eng["layout"] == "fused" and eng["passes"][-2:] == ["apply_supports+kick", "check_equilibrium"]
    assert "eval_rod_forces+plasticity+eval_rod_damping" in eng["passes"]
    assert not any("collision" in p or "gravity" in p for p in eng["passes"])
    assert "launches" not in eng
    assert res["rods"]["CD"]["plastic_strain"] > 0
    rows = list(csv.reader(open(hist)))
    assert rows[0] == ["time", "C.displacement.x", "C.displacement.y", "CD.force"]
    assert float(rows[1][0]) == 0.0 and float(rows[1][1]) == 0.0
    dt = res["dt"]
    assert float(rows[2][0]) == pytest.approx(200 * dt, rel=1e-9)  # history.every = 200 steps
    assert len(rows) - 1 == res["steps"] // 200 + 1
    # the energy ledger balances: work = kinetic + strain + dissipated (to a small remainder)
    e = res["energy"]
    balance = e["kinetic"] + e["strain"] + e["dissipated_damping"] + e["dissipated_plastic"]
    assert balance == pytest.approx(e["work_external"], rel=2e-2)


def test_overrides_and_brief(tmp_path, capsys):
    assert cli.main(["run", scene_path("two_bar.yaml"), "--brief", "--integrator", "euler",
                     "--dt", "1e-4", "--duration", "0.01"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["particles"] == {} and res["rods"] == {}
    assert res["integrator"] == "euler" and res["dt"] == 1e-4 and res["steps"] == 100
    assert res["time"] == pytest.approx(0.01)


def test_f32_precision_runs(tmp_path, capsys):
    assert cli.main(["run", scene_path("two_bar.yaml"), "--precision", "f32"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["precision"] == "f32" and res["status"] == "equilibrium"
    assert any("round-off floor" in w for w in res["warnings"])
    # one ulp of position (1.2e-7 m at 1 m) is EA·ulp/L ≈ 17 N of rod force: 0.24% of 7071 N
    assert res["rods"]["AC"]["force"] == pytest.approx(-1e4 / math.sqrt(2), rel=5e-3)


def test_divergence_is_diagnosed_without_nans(tmp_path, capsys):
    out = tmp_path / "r.json"
    code = cli.main(["run", scene_path("two_bar.yaml"), "--dt", "1e-3", "-o", str(out)])
    assert code == 3
    err = capsys.readouterr().err
    assert "exceeds the stable limit" in err and "diverged" in err
    res = json.loads(out.read_text())  # allow_nan=False in the writer: no NaN can be in here
    assert res["status"] == "diverged" and "too large for rod" in res["message"]
    assert all(math.isfinite(v) for p in res["particles"].values() for v in p["pos"])


def test_bad_override_is_exit_2(capsys):
    assert cli.main(["run", scene_path("two_bar.yaml"), "--dt", "-1"]) == 2
    assert "--dt" in capsys.readouterr().err


def test_warnings_is_an_empty_list_when_nothing(capsys):
    # docs/files.md: `warnings` is always present, an empty list when the checks found nothing
    # (run to its equilibrium, 272 steps: a run cut short of it warns "not at rest yet")
    assert cli.main(["run", scene_path("two_bar.yaml"), "--brief"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["warnings"] == []
