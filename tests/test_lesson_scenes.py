"""The shipped dynamics lesson scenes run as their descriptions say (docs/dynamics.md)."""
import numpy as np

from engine.analysis import statics
from engine.analysis.check import check_structure
from engine.model.model import build_model
from engine.run.result import build_result
from tests.conftest import load, simulate


def test_pratt_member_loss_redistributes_to_the_counter():
    scene = load("pratt_member_loss.yaml")
    model, st, out = simulate(scene)
    assert check_structure(model).indeterminacy == 2
    assert out.status == "completed" and st.warnings == []          # still stable without U2L3
    res = build_result(model, st, out, scene.name)
    assert res["rods"]["U2L3"]["removed"] and res["rods"]["U2L3"]["force"] == 0.0
    r = model.rod_ids.index("U2L3")
    exact = statics.solve(model, rods=np.flatnonzero(np.arange(model.n_rods) != r))["N"]
    # 2 s after the loss (ζ ≈ 0.02 in the first modes) the truss is within 1% of its new statics
    assert np.abs(out.derived["rod_force"] - exact).max() < 0.01 * np.abs(exact).max()
    assert exact[model.rod_ids.index("L2U3")] < -40e3                # the counter takes the shear


def test_guyed_mast_leeward_guys_go_slack_then_the_mast_falls():
    scene = load("guyed_mast.yaml")
    model, st, out = simulate(scene, duration=2.9)
    f = dict(zip(model.rod_ids, out.derived["rod_force"]))
    assert f["G2M2"] == 0.0 and f["G2M1"] > 0 and f["G1M2"] > f["G1M1"] > 0
    model, st, out = simulate(scene)
    assert out.status == "collapsed" and "rod G1M2 removed at t = 3 s" in out.message
    assert any("slack cable G2M2" in w and "node M2 can move" in w for w in st.warnings)
    assert "relies on its cables" in check_structure(model).message


def test_fast_load_bridge_runs_and_its_ledger_closes():
    scene = load("fast_load_bridge.yaml")
    model, st, out = simulate(scene)
    assert out.status == "completed"
    e = out.energy
    work = e["work_loads"] - e["gravity_potential"]
    total = e["kinetic"] + e["strain"] + e["dissipated_damping"] + e["dissipated_plastic"]
    assert abs(total - work) < 0.01 * work
