"""Events: sudden member loss (`events: [{time, remove}]`, docs/dynamics.md).

The settled forces after a removal are checked against the exact direct-stiffness solve of the
structure without the rod (engine/analysis/statics.py) in every layout, integrator and precision; the
removed rod is in the result with `removed: true` and force 0; the energy ledger closes with the
strain energy the rod took away; a removal that leaves a mechanism is a warning and a collapse.
"""
import numpy as np
import pytest

from engine.analysis import statics
from engine.model.model import build_model
from engine.run.result import build_result
from engine.run.runner import make_simulation, run, settings_for
from engine.model.scene import SceneError, load_scene
from tests.conftest import scene_path

# Two X-braced panels, 2 redundant rods; without AE one is left. Loads of 1 kN give strains
# of about 1e-5: the engine's exact geometry then differs from the linear solve by O(1e-5).
PANELS = """
format: fpm-scene/1
name: Two braced panels
simulation: {{dt: auto, integrator: {integrator}, precision: {precision}, duration: {duration},
              {stop} tolerance: 1.0e-7}}
materials:
  steel: {{EA: 1.0e8, damping: {damping}, mass_per_length: 10.0}}
particles:
  - {{id: A, pos: [0.0, 0.0], support: [x, y]}}
  - {{id: B, pos: [2.0, 0.0]}}
  - {{id: C, pos: [4.0, 0.0], support: [y]}}
  - {{id: D, pos: [0.0, 2.0]}}
  - {{id: E, pos: [2.0, 2.0]}}
  - {{id: F, pos: [4.0, 2.0]}}
rods:
  - {{id: AB, nodes: [A, B], material: steel}}
  - {{id: BC, nodes: [B, C], material: steel}}
  - {{id: DE, nodes: [D, E], material: steel}}
  - {{id: EF, nodes: [E, F], material: steel}}
  - {{id: AD, nodes: [A, D], material: steel}}
  - {{id: BE, nodes: [B, E], material: steel}}
  - {{id: CF, nodes: [C, F], material: steel}}
  - {{id: AE, nodes: [A, E], material: steel}}
  - {{id: BD, nodes: [B, D], material: steel}}
  - {{id: BF, nodes: [B, F], material: steel}}
  - {{id: CE, nodes: [C, E], material: steel}}
loads:
  - {{node: B, force: [0.0, {load}], ramp: 0.05}}
  - {{node: E, force: [{push}, {load}], ramp: 0.05}}
events:
  - {{time: 0.1, remove: AE}}
"""


def panels(integrator="verlet", precision="f64", stop=True, load=-1.0e3, damping=6.0e3, duration=2.0):
    text = PANELS.format(integrator=integrator, precision=precision, duration=duration,
                         stop="stop: equilibrium," if stop else "", damping=damping,
                         load=load, push=-0.5 * load)
    return load_scene("panels.yaml", text=text)


def settle(scene, layout="auto"):
    model = build_model(scene)
    st = settings_for(scene, model, layout=layout)
    sim = make_simulation(model, st)
    return model, st, run(sim, st), sim


def exact_without(model, rod):
    keep = np.flatnonzero(np.array(model.rod_ids) != rod)
    return statics.solve(model, rods=keep)["N"]


@pytest.mark.parametrize("integrator,precision,layout,stop", [
    ("verlet", "f64", "fused", True),
    ("euler", "f64", "fused", True),
    ("taylor2", "f64", "fused", True),
    ("verlet", "f32", "fused", True),
    ("verlet", "f64", "gather", True),      # one-pass gather (tracks the residual)
    ("verlet", "f64", "gather", False),     # two-pass gather (store), run by duration
    ("verlet", "f64", "atomic", True),
])
def test_settled_forces_after_the_loss_equal_the_exact_solve_without_the_rod(integrator, precision, layout, stop):
    # The engine's geometry is exact; the linear solve's differs from it by ~5·ε_max of the
    # forces (measured: 5.0e-6, 5.1e-5, 5.1e-4 at ε_max = 1e-6, 1e-5, 1e-4: linear in the load,
    # the same for every integrator). f64 runs at ε_max = 1e-6 (tolerance 2e-5 of the peak).
    # f32's force noise is ~ eps32·|x|·EA/L0 ≈ 6e-8·4·5e7 = 12 N: it runs at ε_max = 1e-4
    # (forces ~10 kN, geometry 5e-4) with a tolerance of 2e-3 of the peak.
    load = -1.0e4 if precision == "f32" else -1.0e2
    scene = panels(integrator, precision, stop, load=load, damping=2.0e4, duration=3.0 if stop else 1.5)
    model, st, out, sim = settle(scene, layout)
    assert out.status == ("equilibrium" if stop else "completed"), out.message
    assert sim.layout == layout
    if not stop:
        assert sim.plan.rods_by == "store"
    exact = exact_without(model, "AE")
    force = out.derived["rod_force"]
    ae = model.rod_ids.index("AE")
    assert force[ae] == 0.0 and out.derived["removed"][ae]
    peak = np.abs(exact).max()
    tol = 2e-3 if precision == "f32" else 2e-5
    assert np.abs(force - exact).max() < tol * peak
    # and it is not the intact structure's answer (the loss changed the forces by ~ 40% of the peak)
    intact = statics.solve(model)["N"]
    assert np.abs(force - intact).max() > 0.2 * peak


def test_removed_rod_in_the_result_and_the_energy_ledger_closes():
    scene = panels(stop=False, damping=2.0e3, duration=0.5)
    model, st, out, sim = settle(scene)
    res = build_result(model, st, out, scene.name)
    assert res["rods"]["AE"]["removed"] is True and res["rods"]["AE"]["force"] == 0.0
    assert all(r["removed"] is False for k, r in res["rods"].items() if k != "AE")
    e = res["energy"]
    # the rod held 1/2·EA·L0·ε² at the cut: the intact structure run to t = 0.1 s (the same
    # steps, bit for bit, up to the event's) gives ε there
    intact = model.with_changes(events=())
    st0 = settings_for(scene, intact, duration=0.1)
    assert st0.dt == st.dt
    x = run(make_simulation(intact, st0), st0).state.x
    ae = model.rod_ids.index("AE")
    a, b = model.rod_nodes[ae]
    L0 = model.rest_length[ae]
    eps = (np.linalg.norm(x[b] - x[a]) - L0) / L0
    assert e["dissipated_removal"] == pytest.approx(0.5 * 1e8 * L0 * eps ** 2, rel=1e-6)
    total = e["kinetic"] + e["strain"] + e["dissipated_damping"] + e["dissipated_plastic"] + e["dissipated_removal"]
    # the balance within 1% of the work (the intact structure's own ledger error here is
    # −0.82%, measured; with the removal −0.54%); without the removal's term it would be off by 5%
    assert abs(total - e["work_external"]) < 1e-2 * e["work_external"]
    assert e["dissipated_removal"] > 0.04 * e["work_external"]


def test_the_event_happens_at_its_step_whatever_the_chunking():
    scene = panels(stop=False, damping=2.0e3, duration=0.3)
    model = build_model(scene)
    st = settings_for(scene, model)
    a = run(make_simulation(model, st), st)
    b = run(make_simulation(model, st), st, max_chunk=7)
    assert np.array_equal(a.state.x, b.state.x)
    assert a.energy["dissipated_removal"] == b.energy["dissipated_removal"]


def test_a_loss_that_leaves_a_mechanism_warns_and_collapses():
    text = open(scene_path("pratt_bridge.yaml")).read().replace("stop: equilibrium", "")
    text += "events:\n  - {time: 0.5, remove: U1L2}\n"
    scene = load_scene("pratt_cut.yaml", text=text)
    model = build_model(scene)
    st = settings_for(scene, model, duration=6.0)
    assert st.warnings == []                       # the intact truss is stable
    out = run(make_simulation(model, st), st)
    assert any("at t = 0.5 s, without rod U1L2" in w and "L1-L2-U2-U1 can rack" in w for w in st.warnings)
    assert out.status == "collapsed"
    assert "rod U1L2 removed at t = 0.5 s" in out.message
    assert 0.5 < out.time < 6.0


@pytest.mark.parametrize("events,place,what", [
    ("[{time: 1.0, remove: XY}]", "events[0].remove", "unknown rod 'XY'"),
    ("[{time: -1.0, remove: AE}]", "events[0].time", "must not be negative"),
    ("[{time: soon, remove: AE}]", "events[0].time", "expected a number"),
    ("[{time: .nan, remove: AE}]", "events[0].time", "finite"),
    ("[{time: 1.0}]", "events[0]", "missing required key 'remove'"),
    ("[{time: 1.0, remove: AE, when: 2}]", "events[0].when", "unknown key"),
    ("[{time: 1.0, remove: AE}, {time: 2.0, remove: AE}]", "events[1].remove", "already removed"),
    ("{time: 1.0, remove: AE}", "events", "expected a list"),
])
def test_bad_events_are_refused_naming_the_place(events, place, what):
    text = PANELS.format(integrator="verlet", precision="f64", duration=1.0, stop="", damping=1.0,
                         load=-1.0, push=0.0)
    text = text.split("events:")[0] + f"events: {events}\n"
    with pytest.raises(SceneError) as e:
        load_scene("bad.yaml", text=text)
    msg = str(e.value)
    assert msg.startswith(f"bad.yaml: {place}: ") and what in msg and "\n" not in msg


def test_events_in_static_mode_are_refused(tmp_path):
    text = PANELS.format(integrator="verlet", precision="f64", duration=1.0, stop="", damping=1.0,
                         load=-1.0, push=0.0).replace("duration: 1.0,", "duration: 1.0, mode: static,")
    p = tmp_path / "static.yaml"
    p.write_text(text)
    from tools.cli import main
    assert main(["run", str(p)]) == 2
