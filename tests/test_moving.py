"""Moving loads (docs/scene-format.md): the scene keys and their errors, the share between a segment's end
particles (hand values), every kernel layout against the NumPy reference step to round-off,
results independent of how the steps are chunked, and the external-work ledger."""
import hashlib

import numpy as np
import pytest

from engine.core import reference
from engine.model.model import build_model
from engine.model.scene import SceneError
from engine.core.pool import acquire      # a kept, compiled Simulation re-filled (engine/core/pool.py)
from tests.test_effects import random_truss, scene

LAYOUTS = ("fused", "atomic", "gather")


def bridge(**load):
    """Three deck particles 0–2–5 m apart (segments of 2 and 3 m), pinned ends, two rods."""
    parts = [{"id": "A", "pos": [0, 0], "support": "pin"}, {"id": "B", "pos": [2, 0], "mass": 1.0},
             {"id": "C", "pos": [5, 0], "support": "pin"}]
    ld = {"moving": {"path": ["A", "B", "C"], "speed": 2.0, "start": 1.0}, "force": [0, -6.0]}
    ld.update(load)
    return scene(particles=parts, rods=[{"id": "AB", "nodes": ["A", "B"], "EA": 1e4},
                                        {"id": "BC", "nodes": ["B", "C"], "EA": 1e4}], loads=[ld])


@pytest.mark.parametrize("layout", LAYOUTS)
def test_share_between_segment_ends(layout):
    """At distance s = v (t − start): on A–B (0..2 m) A carries 1 − s/2, B s/2; on B–C (2..5 m)
    B carries 1 − (s − 2)/3, C (s − 2)/3; nothing before the start or past C (s > 5 m)."""
    m = build_model(bridge())
    assert m.n_moving == 1 and list(m.path_s) == [0.0, 2.0, 5.0]
    sim = acquire(m, dt=1e-4, layout=layout)
    assert "loads" in sim.effects
    for t, share in [(0.5, (0, 0, 0)), (1.0, (1, 0, 0)), (1.5, (0.5, 0.5, 0)), (2.0, (0, 1, 0)),
                     (2.5, (0, 2 / 3, 1 / 3)), (3.5, (0, 0, 1)), (3.6, (0, 0, 0))]:
        expect = np.array([[0, -6.0 * w] for w in share])
        assert m.external_force(t, with_gravity=False) == pytest.approx(expect, abs=1e-12), t
        sim.t = t
        sim.refresh()
        # f = loads + rods (the rods are unstrained): the refresh's nodal forces are the loads
        assert sim.d.out.f.to_numpy()[:3] == pytest.approx(expect, abs=1e-12), t


def test_ramp_and_schedule_scale_a_moving_load():
    m = build_model(bridge(ramp=3.0))
    assert m.external_force(1.5, with_gravity=False)[:, 1] == pytest.approx([-1.5, -1.5, 0])
    m = build_model(bridge(schedule=[[0, 2.0], [10, 2.0]]))
    assert m.external_force(2.0, with_gravity=False)[:, 1] == pytest.approx([0, -12.0, 0])
    assert m.settle_time == pytest.approx(3.5)          # the load leaves the path at t = 1 + 5/2


@pytest.mark.parametrize("load,msg", [
    ({"moving": {"path": ["A", "X"], "speed": 1.0}}, "loads[0].moving.path[1]: unknown particle 'X'"),
    ({"moving": {"path": ["A"], "speed": 1.0}}, "loads[0].moving.path: expected a list of at least two"),
    ({"moving": {"path": ["A", "A"], "speed": 1.0}}, "loads[0].moving.path[1]: the segment from 'A' to 'A'"),
    ({"moving": {"path": ["A", "B"], "speed": 0}}, "loads[0].moving.speed: must be positive"),
    ({"moving": {"path": ["A", "B"], "speed": ".inf"}}, "loads[0].moving.speed: expected a number"),
    ({"moving": {"path": ["A", "B"], "speed": float("inf")}}, "loads[0].moving.speed: must be a finite"),
    ({"moving": {"path": ["A", "B"], "speed": 1.0}, "force": [0, float("nan")]}, "loads[0].force[1]: must be a finite"),
    ({"moving": {"path": ["A", "B"], "speed": 1.0}, "ramp": 1.0, "schedule": [[0, 1]]}, "give either 'ramp'"),
    ({"moving": {"path": ["A", "B"], "speed": 1.0, "start": -1}}, "loads[0].moving.start: must not be negative"),
    ({"moving": {"path": ["A", "B"], "speed": 1.0, "speed2": 1}}, "loads[0].moving.speed2: unknown key"),
    ({"moving": {"path": ["A", "B"]}}, "loads[0].moving: missing required key 'speed'"),
    ({"moving": {"path": ["A", "B"], "speed": 1.0}, "node": "A"}, "loads[0].node: unknown key"),
    ({"moving": [1, 2]}, "loads[0].moving: expected a mapping"),
])
def test_bad_moving_loads_are_one_line_errors(load, msg):
    doc = {"force": [0, -1.0]}
    doc.update(load)
    with pytest.raises(SceneError) as e:
        bridge(**doc)
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_moving_load_in_static_mode_is_refused():
    """Static mode relaxes to the equilibrium under the final loads: a moving load has left."""
    with pytest.raises(SceneError, match=r"loads\[0\].moving: a moving load needs simulation.mode: dynamic"):
        scene(simulation={"mode": "static"}, particles=[{"id": "A", "pos": [0, 0], "mass": 1}],
              loads=[{"moving": {"path": ["A", "B"], "speed": 1}, "force": [0, 1]}])


def moving_truss(seed=3, n=12):
    sc = random_truss(seed=seed, n=n)
    ids = sc.particle_ids
    path = [ids[2], ids[5], ids[3], ids[7], ids[5]]        # revisits a particle; 4 segments
    raw = dict(sc.raw)
    raw["loads"] = list(raw["loads"]) + [
        {"moving": {"path": path, "speed": 40.0, "start": 0.004}, "force": [3.0, -40.0]},
        {"moving": {"path": [ids[9], ids[4]], "speed": 25.0}, "force": [-20.0, 5.0], "ramp": 0.02}]
    return scene(**{k: v for k, v in raw.items() if k not in ("format", "name")})


@pytest.mark.parametrize("integrator,layout", [("verlet", "fused"), ("euler", "fused"),
                                               ("verlet", "atomic"), ("verlet", "gather")])
def test_taichi_equals_numpy_reference_with_moving_loads(integrator, layout):
    m = build_model(moving_truss())
    assert m.n_moving == 2
    eff = frozenset({"gravity", "loads", "rods", "plasticity", "damping"})
    dt = 2e-4
    sim = acquire(m, effects=eff, integrator=integrator, dt=dt, layout=layout)
    st = m.state()
    a, st = reference.initial_accel(m, st, eff)
    for block in range(6):                   # 0.06 s: both loads travel their whole path
        sim.advance(50)
        for _ in range(50):
            st, a, F, R = reference.step(m, st, a, dt, integrator, eff)
        got = sim.get_state()
        assert np.abs(got.x - st.x).max() <= 1e-11 * np.abs(st.x).max(), f"block {block}"
        assert np.abs(got.v - st.v).max() <= 1e-8 * max(np.abs(st.v).max(), 1e-12)
        assert np.abs(got.eps_p - st.eps_p).max() <= 1e-11


def _hash(sim):
    s = sim.get_state()
    return hashlib.sha256(s.x.tobytes() + s.v.tobytes() + s.eps_p.tobytes()).hexdigest()


@pytest.mark.parametrize("layout", ["fused", "atomic"])
def test_chunking_does_not_change_the_result(layout):
    """Each step evaluates the moving load at its own time t0 + k·dt: 300 steps in one call or
    in uneven chunks give the same bits."""
    m = build_model(moving_truss(seed=4))
    eff = frozenset({"loads", "rods", "damping"})
    sim = acquire(m, effects=eff, dt=2e-4, layout=layout)
    sim.advance(300)
    t_one, h_one = sim.t, _hash(sim)
    sim.set_state(m.state())                 # the same kernels, from the start again
    for n in (1, 7, 50, 13, 100, 129):
        sim.advance(n)
    assert sim.t == t_one
    assert _hash(sim) == h_one


def test_external_work_ledger():
    """The ledger's external work is Σ F·v·dt. Here the moving load is the only force from
    outside (along the rods, 6 N, across A–B–C): at every instant kinetic + strain energy plus
    the damping losses equal the work it has done, up to the ledger's quadrature (F at the end
    of the step times the half-step velocity, first order in dt like the fixed loads' ledger):
    ≈ 0.2% of the peak work at ω·dt ≈ 0.09, half that at dt/2."""
    rods = [{"id": "AB", "nodes": ["A", "B"], "EA": 1e4, "damping": 5.0},
            {"id": "BC", "nodes": ["B", "C"], "EA": 1e4, "damping": 5.0}]
    sc = bridge(force=[6.0, 0.0])
    sc = scene(**dict({k: v for k, v in sc.raw.items() if k not in ("format", "name")}, rods=rods))
    m = build_model(sc)
    sim = acquire(m, dt=1e-3)
    assert sim.effects == {"loads", "rods", "damping"}
    errors = []
    for dt in (1e-3, 5e-4):
        sim.dt = dt
        sim.set_state(m.state())
        sim.reset_ledgers()
        work, total = [], []
        for _ in range(16):                  # the load crosses from t = 1 s to 3.5 s
            sim.advance(int(round(0.25 / dt)))
            e = sim.measure()
            work.append(e["work_loads"])
            total.append(e["kinetic"] + e["strain"] + e["dissipated_damping"])
        work, total = np.array(work), np.array(total)
        assert work.max() > 1e-3             # ≈ F²/2k with the load on B
        errors.append(np.abs(total - work).max() / work.max())
    assert errors[0] <= 3e-3
    assert 0.4 <= errors[1] / errors[0] <= 0.6


def test_session_drive_load_and_undo():
    """The window's "drive a 100 kN load across": Session.drive_load starts a moving load now;
    it acts where the load is at each step; undo takes it away; a deleted path particle drops
    it; the saved scene keeps it."""
    from engine.session.commands import CommandError, Session
    from engine.model.scene import parse_scene
    from tests.conftest import load
    s = Session(build_model(load("pratt_bridge.yaml")))
    s.run.step(10)
    before, t0 = s.model, s.sim.t
    deck = ["L0", "L1", "L2", "L3", "L4"]
    assert s.deck_path() == deck
    k = s.drive_load(None, [0.0, -100e3], speed=4.0)
    assert k == 0 and s.model.n_moving == 1 and s.model.move_start[0] == t0
    assert s.log[-1][0] == "drive_load"
    s.run.step(2000)                             # dt·2000 later the load is between L0 and L1
    at = s.model.moving_position(0, s.sim.t)
    ids = s.model.particle_ids
    assert at is not None and ids[at[0]] == "L0" and ids[at[1]] == "L1"
    assert at[2] == pytest.approx(4.0 * (s.sim.t - t0) / 4.0)
    doc = s.scene_document()
    assert doc["loads"][-1]["moving"]["path"] == deck
    assert parse_scene(doc, "saved.yaml").moving_loads[0]["speed"] == 4.0
    assert s.undo() and s.model is before and s.model.n_moving == 0
    for bad in (["L0"], ["L0", "L0"], ["L0", "Q"]):
        with pytest.raises(CommandError):
            s.drive_load(bad, [0, -1e3], 1.0)
    with pytest.raises(CommandError):
        s.drive_load(deck, [0, -1e3], 0.0)
    s.drive_load(["L3", "L4"], [0, -1e3], 1.0)
    s.drive_load(deck, [0, -1e3], 1.0)
    s.delete(("particle", ids.index("L1")))
    assert s.model.n_moving == 1
    assert [s.model.particle_ids[i] for i in s.model.moving_paths()[0]] == ["L3", "L4"]


def test_pratt_crossing_follows_the_influence_lines():
    """A slow crossing (100 kN at 4 m/s over a bridge whose first period is ~0.03 s): when the
    vehicle is at a panel point, every member force equals P × its influence ordinate there,
    from the direct-stiffness solver for a unit load at that point (≤ 1% of the member's peak
    P·|IL|). The diagonal U1L2 changes sign between L1 and L2 (the textbook shape)."""
    from engine.analysis import statics
    from engine.run.runner import make_simulation, settings_for
    from tests.conftest import load
    sc = load("pratt_crossing.yaml")
    m = build_model(sc)
    ids = m.particle_ids
    deck = [ids.index(f"L{q}") for q in range(5)]
    P, v, t_start = 100e3, 4.0, 0.5
    influence = np.zeros((5, m.n_rods))       # N per newton downwards at L0 … L4
    for q, i in enumerate(deck):
        F = np.zeros((m.n_particles, 2))
        F[i, 1] = -1.0
        influence[q] = statics.solve(m, F=F)["N"]
    st = settings_for(sc, m)
    sim = make_simulation(m, st)
    got = np.zeros((5, m.n_rods))
    for q in range(1, 5):
        t_q = t_start + 4.0 * q / v           # the vehicle at Lq
        sim.advance(int(round(t_q / st.dt)) - sim.steps_taken)
        got[q] = sim.derived()["rod_force"]
    peak = P * np.abs(influence).max(axis=0)
    zero = peak < 1e-9 * P                   # L2U2 carries nothing from deck loads: within 0.1% of P
    assert list(np.array(m.rod_ids)[zero]) == ["L2U2"]
    peak[zero] = 0.1 * P
    err = np.abs(got[1:4] - P * influence[1:4]) / peak
    assert err.max() <= 1e-2, dict(zip(m.rod_ids, err.max(axis=0)))
    d = m.rod_ids.index("U1L2")
    assert influence[1, d] * influence[2, d] < 0 and got[1, d] * got[2, d] < 0
