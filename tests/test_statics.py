"""Static trusses at `stop: equilibrium` against the direct-stiffness solution (within 0.1%)."""
import numpy as np
import pytest

from engine.analysis import statics
from engine.model.model import build_model
from tests.conftest import load, scaled_loads, simulate


def compare(name, factor=1.0, rel=1e-3):
    scene = load(name)
    model = scaled_loads(build_model(scene), factor)
    m, st, out = simulate(scene, model=model)
    assert out.status == "equilibrium", out.message
    exact = statics.solve(m)
    N, R, U = exact["N"], exact["reaction"], exact["u"]
    got_N = out.derived["rod_force"]
    got_R = np.where(m.support, out.derived["reaction"], 0)
    got_U = out.state.x - m.x0
    assert np.abs(got_N - N).max() <= rel * np.abs(N).max()
    assert np.abs(got_R - R).max() <= rel * np.abs(R).max()
    assert np.abs(got_U - U).max() <= rel * np.abs(U).max()
    # supports balance the loads: Σ reactions + Σ loads = 0
    F = m.external_force(np.inf)
    assert np.abs(got_R.sum(axis=0) + F.sum(axis=0)).max() <= 1e-6 * np.abs(F).max()
    return m, out, exact


def test_pratt_bridge_matches_direct_stiffness():
    m, out, exact = compare("pratt_bridge.yaml")
    # the mid-span vertical carries nothing under these loads (as in the lecture figure)
    assert abs(out.derived["rod_force"][m.rod_ids.index("L2U2")]) < 1e-3 * np.abs(exact["N"]).max()


def test_hyperstatic_square_below_yield_matches_direct_stiffness():
    # 200 kN: below first yield (CD carries 0.896·P = 179 kN < 215 kN)
    m, out, exact = compare("hyperstatic_square.yaml", factor=200e3 / 260e3)
    assert not np.any(out.state.eps_p)
    assert exact["N"][m.rod_ids.index("CD")] == pytest.approx(0.896 * 200e3, rel=2e-3)


def test_two_bar_matches_closed_form():
    m, out, exact = compare("two_bar.yaml")
    assert out.derived["rod_force"] == pytest.approx([-1e4 / np.sqrt(2)] * 2, rel=1e-3)


def test_hyperstatic_square_cd_yields_first_at_260kN():
    m, st, out = simulate("hyperstatic_square.yaml")
    assert out.status == "equilibrium"
    cd = m.rod_ids.index("CD")
    yielded = np.flatnonzero(out.state.eps_p != 0)
    assert list(yielded) == [cd]   # CD alone went plastic; no mechanism formed
    assert out.derived["rod_force"][cd] == pytest.approx(215e3, rel=2e-3)
