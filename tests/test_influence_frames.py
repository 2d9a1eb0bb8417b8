"""Influence lines on frames (docs/frames.md): a beam end's moment and a beam's shear for a unit
downward load moving along the beam, from the frame solve and the engine's static runs, against
textbook closed forms.

Sign convention: a beam's end moment is the moment its end particle exerts on it, counter-
clockwise positive (the result file's `moment`). A downward load on a propped cantilever hogs
the clamp A (tension on top): the moment on the first beam's start is then +M_A, with
M_A = a·b·(L + b)/(2L²) for the load at a from the clamp, b = L − a.

The engine against the frame solve: within 5e-3 of the line's peak, the tolerance of the truss
lines (tests/test_influence.py). It is a margin, not the error: each run stops at a residual of
1e-10 of its load (force_method.stage_settings) at rotations of ~1e-5 rad, where the
co-rotational law's neglected terms are ~1e-10 relative; measured 3e-8 of the peak here.
"""
import os

import numpy as np
import pytest

from engine.analysis import frame_statics
from engine.lessons.influence import InfluenceError, influence
from engine.model.model import build_model
from tests.conftest import SCENES, load

ENGINE_TOL = 5e-3        # of the peak, as the truss lines (above)


def test_clamp_moment_of_a_propped_cantilever_against_the_closed_form():
    m = build_model(load("propped_cantilever.yaml"))          # A clamped at x = 0, prop B at 6 m
    res = influence(m, "AC", ["A", "C", "M", "E", "B"], quantity="moment", end="A")
    assert res["quantity"] == "moment" and res["end"] == "start" and res["unit"] == "N m/N"
    L = 6.0
    x = np.array(res["positions"])
    closed = x * (L - x) * (2 * L - x) / (2 * L * L)              # a·b·(L + b)/(2L²)
    nodes = np.isin(x, [0.0, 1.5, 3.0, 4.5, 6.0])                # the path particles
    assert np.array(res["exact"])[nodes] == pytest.approx(closed[nodes], abs=1e-9)
    # between particles the load is shared between them (a deck stringer): straight there
    mid = np.array(res["exact"])[~nodes]
    ends = np.array(res["exact"])[nodes]
    assert mid == pytest.approx(0.5 * (ends[:-1] + ends[1:]), abs=1e-9)
    assert res["exact"][4] == pytest.approx(3 * L / 16, abs=1e-9)   # 3PL/16 per newton at mid-span
    peak = max(abs(v) for v in res["exact"])
    assert np.abs(np.array(res["values"]) - res["exact"]).max() <= ENGINE_TOL * peak
    assert res["max_error_of_peak"] <= ENGINE_TOL
    # the same moment named by the other beam's end at A is none: A has one beam; by 'start' it is
    same = influence(m, "AC", ["A", "C", "M", "E", "B"], quantity="moment", end="start", engine=False)
    assert same["exact"] == res["exact"] and "values" not in same


def test_continuous_beam_interior_support_moment_at_every_path_node():
    m = build_model(load("continuous_beam.yaml"))             # A pin, B and C rollers, two 5 m spans
    path = ["A", "M1", "B", "M2", "C"]
    res = influence(m, "M1B", path, quantity="moment", end="B", envelope=True)
    assert res["end"] == "end"
    r = m.rod_ids.index("M1B")
    ids = m.particle_ids
    for node, x in zip(path, (0.0, 2.5, 5.0, 7.5, 10.0)):
        F = np.zeros((m.n_particles, 3))
        F[ids.index(node), 1] = -1.0
        direct = frame_statics.solve(m, F=F)["moment"][r, 1]
        k = res["positions"].index(x)
        assert res["exact"][k] == pytest.approx(direct, abs=1e-12)
    # the closed form of two equal spans: a load at a in the first span, M_B = a(L² − a²)/(4L²)
    # hogging (tension on top): counter-clockwise on M1B's end (at B) is −M_B
    L, a = 5.0, 2.5
    assert res["exact"][res["positions"].index(2.5)] == pytest.approx(-a * (L * L - a * a) / (4 * L * L), abs=1e-9)
    assert res["exact"][res["positions"].index(5.0)] == 0.0          # on the support: no moment
    peak = np.abs(res["exact"]).max()
    assert np.abs(np.array(res["values"]) - res["exact"]).max() <= ENGINE_TOL * peak
    # the envelope: each beam's moment at its end, the engine's and the exact extremes
    env = res["envelope"]
    assert set(env) == set(m.rod_ids)
    assert env["M1B"]["min_exact"] == pytest.approx(min(res["exact"]), abs=1e-12)


def test_shear_and_axial_of_a_beam():
    m = build_model(load("propped_cantilever.yaml"))
    res = influence(m, "EB", ["A", "C", "M", "E", "B"], quantity="shear", engine=False)
    # EB's shear is the prop's reaction (its end B is free to turn: M_B = 0): R_B per newton
    # = a²(3L − a)/(2L³) for the load at a; shear = (M_E + M_B)/L with M_E counter-clockwise
    # on EB at E
    L = 6.0
    x = np.array(res["positions"])
    nodes = np.isin(x, [0.0, 1.5, 3.0, 4.5])
    RB = x ** 2 * (3 * L - x) / (2 * L ** 3)
    ex = np.array(res["exact"])
    assert np.abs(ex[nodes]) == pytest.approx(RB[nodes], abs=1e-9)
    ax = influence(m, "EB", ["A", "C", "M", "E", "B"], engine=False)
    assert "quantity" not in ax and np.abs(ax["exact"]).max() <= 1e-9     # a horizontal beam: no axial force


def test_a_quantity_the_rod_does_not_have_is_one_line(capsys):
    from tools import cli
    pratt = os.path.join(SCENES, "pratt_bridge.yaml")
    assert cli.main(["influence", pratt, "--rod", "U1L2", "--quantity", "moment", "--end", "start",
                     "--path", "L0,L1"]) == 2
    err = capsys.readouterr().err
    assert "not a beam" in err and len(err.strip().splitlines()) == 1
    cont = os.path.join(SCENES, "continuous_beam.yaml")
    for extra, said in ((["--quantity", "moment"], "--end start|end"),
                        (["--quantity", "shear", "--end", "B"], "only --quantity moment has an end"),
                        (["--quantity", "moment", "--end", "Q"], "expected start, end, M1 or B")):
        assert cli.main(["influence", cont, "--rod", "M1B", "--path", "A,M1"] + extra) == 2
        err = capsys.readouterr().err
        assert said in err and len(err.strip().splitlines()) == 1
    with pytest.raises(InfluenceError, match="no rod 'XX'"):
        influence(build_model(load("continuous_beam.yaml")), "XX", ["A", "M1"], quantity="moment", end="start")


def test_fpm_influence_on_a_frame_writes_json_and_png(tmp_path):
    import json
    from tools import cli
    out, png = tmp_path / "i.json", tmp_path / "i.png"
    assert cli.main(["influence", os.path.join(SCENES, "propped_cantilever.yaml"), "--rod", "AC",
                     "--quantity", "moment", "--end", "A", "--path", "A,M,B", "-o", str(out),
                     "--png", str(png)]) == 0
    res = json.loads(out.read_text())
    assert res["format"] == "fpm-influence/1" and res["quantity"] == "moment" and len(res["values"]) == 5
    from PIL import Image
    assert np.asarray(Image.open(png).convert("L")).std() > 10
