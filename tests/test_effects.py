"""Layer (a) and (b): each effect alone on one or two particles against its hand formula, and
the composition of effects equal to their sum (STYLE §8)."""
import math

import numpy as np
import pytest

from engine.core.stages import stage_names as stages
from engine.model.model import build_model
from engine.model.scene import parse_scene
from engine.core.pool import acquire      # a kept, compiled Simulation re-filled (engine/core/pool.py)


def scene(**kw):
    doc = {"format": "fpm-scene/1", "name": "t"}
    doc.update(kw)
    return parse_scene(doc, "test.yaml")


def sim_for(sc, integrator="verlet", dt=1e-3, effects=None, layout="auto", **kw):
    m = build_model(sc)
    return m, acquire(m, effects=effects, integrator=integrator, dt=dt, layout=layout, **kw)


@pytest.mark.parametrize("integrator", ["verlet", "taylor2", "euler"])
def test_gravity_free_fall(integrator):
    """Constant acceleration: verlet and taylor2 are exact, x = x0 + v0 t + g t²/2; symplectic
    Euler gives x_n = x0 + v0 t + g dt² n(n+1)/2."""
    sc = scene(gravity=[0, -9.81], particles=[{"id": "P", "pos": [0, 10], "vel": [1.0, 2.0], "mass": 2.0}])
    m, sim = sim_for(sc, integrator, dt=1e-3)
    assert stages(sim.passes).count("eval_gravity") == 1 and "eval_loads" not in stages(sim.passes)
    n = 1000
    sim.advance(n)
    x = sim.get_state().x[0]
    t = n * 1e-3
    if integrator == "euler":
        y = 10 + 2.0 * t - 9.81 * 1e-6 * n * (n + 1) / 2
    else:
        y = 10 + 2.0 * t - 0.5 * 9.81 * t * t
    assert x[0] == pytest.approx(t * 1.0, rel=1e-12)
    assert x[1] == pytest.approx(y, rel=1e-12)


def test_load_constant_ramp_schedule():
    """Load factors: constant 1; ramp min(t/T, 1); schedule piecewise linear, held at the ends."""
    parts = [{"id": f"P{k}", "pos": [k, 0], "mass": 1.0} for k in range(3)]
    sc = scene(particles=parts, loads=[
        {"node": "P0", "force": [3.0, 0]},
        {"node": "P1", "force": [0, 2.0], "ramp": 2.0},
        {"node": "P2", "force": [4.0, 4.0], "schedule": [[0, 0], [1, 1], [2, -0.5]]}])
    m, sim = sim_for(sc)
    for t, f1, f2 in [(0.0, 0, 0), (0.5, 0.25, 0.5), (1.0, 0.5, 1.0), (1.5, 0.75, 0.25),
                      (3.0, 1.0, -0.5)]:
        sim.t = t
        sim.refresh()
        f = sim.d.out.f.to_numpy()[:3]
        assert f[0] == pytest.approx([3.0, 0])
        assert f[1] == pytest.approx([0, 2.0 * f1])
        assert f[2] == pytest.approx([4.0 * f2, 4.0 * f2])
        assert m.external_force(t, with_gravity=False) == pytest.approx(f)


def one_rod(EA=1e6, extra=None, support_b=None, vel_b=(0, 0), **rodkw):
    pb = {"id": "B", "pos": [2.0, 0.0], "mass": 1.0, "vel": list(vel_b)}
    if support_b:
        pb["support"] = support_b
    rod = {"id": "AB", "nodes": ["A", "B"], "EA": EA, "rest_length": 2.0}
    rod.update(rodkw)
    return scene(particles=[{"id": "A", "pos": [0, 0], "support": ["x", "y"]}, pb], rods=[rod], **(extra or {}))


def test_rod_hooke_and_reaction():
    """F = EA (L − L0)/L0; the support reacts with −F; the free node is pulled back."""
    sc = one_rod(EA=1e6)
    m, sim = sim_for(sc)
    st = m.state()
    st.x[1] = [2.002, 0.0]
    sim.set_state(st)
    sim.refresh()
    F = 1e6 * 0.002 / 2.0
    assert sim.derived()["rod_force"][0] == pytest.approx(F, rel=1e-12)
    assert sim.d.out.f.to_numpy()[1] == pytest.approx([-F, 0], rel=1e-12)
    # the rod pulls A towards B with +F (along +x); the support holds it with −F
    assert sim.d.out.reaction.to_numpy()[0] == pytest.approx([-F, 0], rel=1e-12)
    assert sim.d.out.reaction.to_numpy()[1] == pytest.approx([0, 0])


def epp(path, EA, fyt, fyc):
    """Elastic–perfectly plastic return map, written independently of the engine."""
    p, out = 0.0, []
    for e in path:
        if EA * (e - p) > fyt:
            p = e - fyt / EA
        elif EA * (e - p) < -fyc:
            p = e + fyc / EA
        out.append((EA * (e - p), p))
    return out


def test_plasticity_load_unload_reverse():
    """Paper Figure 1: forces capped at each limit, plastic strain exact, unloading slope EA."""
    EA, fyt, fyc, L0 = 1e6, 100.0, 150.0, 2.0
    sc = one_rod(EA=EA, yield_tension=fyt, yield_compression=fyc)
    m, sim = sim_for(sc)
    assert "eval_rod_forces+plasticity" in sim.passes     # one loop: Hooke and the return map
    et, ec = fyt / EA, fyc / EA
    path = [0, 0.5 * et, et, 2 * et, 3 * et, 2.5 * et, 2 * et, 0, -ec, -3 * ec, -2 * ec, 0, 4 * et, 0]
    expect = epp(path, EA, fyt, fyc)
    st = m.state()
    prev = None
    for e, (F, p) in zip(path, expect):
        st.x[1] = [L0 * (1 + e), 0]
        sim.d.st.x.from_numpy(np.pad(st.x, ((0, sim.capacity['particles'] - 2), (0, 0))))
        sim.prime(again=True)  # one force evaluation that updates the plastic strain
        got_F = sim.derived()["rod_force"][0]
        got_p = sim.d.st.eps_p.to_numpy()[0]
        assert got_F == pytest.approx(F, rel=1e-9, abs=1e-9)
        assert got_p == pytest.approx(p, rel=1e-9, abs=1e-15)
        assert -fyc - 1e-9 <= got_F <= fyt + 1e-9
        if prev is not None and got_p == prev[1]:  # elastic step: slope EA
            assert got_F - prev[0] == pytest.approx(EA * (e - prev[2]), rel=1e-9, abs=1e-9)
        prev = (got_F, got_p, e)
    # the cycle went through both limits
    assert max(f for f, _ in expect) == pytest.approx(fyt) and min(f for f, _ in expect) == pytest.approx(-fyc)


def test_rod_damping_force():
    """Eq. 6: F_d = −C·(relative axial velocity): B moving away at 0.3 m/s along the rod."""
    C = 500.0
    sc = one_rod(EA=1e6, damping=C, vel_b=(0.3, 0.4))
    m, sim = sim_for(sc)
    assert "eval_rod_damping" in stages(sim.passes)
    sim.refresh()
    fd = sim.d.out.fd.to_numpy()[:2]
    assert fd[1] == pytest.approx([-C * 0.3, 0], rel=1e-12)   # only the axial 0.3 m/s counts
    assert fd[0] == pytest.approx([C * 0.3, 0], rel=1e-12)
    assert sim.d.out.reaction.to_numpy()[0] == pytest.approx([-C * 0.3, 0], rel=1e-12)
    assert sim.derived()["rod_force"][0] == 0.0  # the reported force excludes damping


def test_damped_oscillator_decay():
    """A rod–mass oscillator with damping: amplitude decays as exp(−ζ ω t) (ζ = C/(2√(k m)))."""
    k_ax, m_b, C = 1e4, 1.0, 4.0
    sc = one_rod(EA=k_ax * 2.0, damping=C, support_b=["y"])
    m, sim = sim_for(sc, dt=1e-4)
    st = m.state()
    st.x[1] = [2.01, 0]
    sim.set_state(st)
    omega = math.sqrt(k_ax / m_b)
    zeta = C / (2 * math.sqrt(k_ax * m_b))
    wd = omega * math.sqrt(1 - zeta ** 2)
    T = 2 * math.pi / wd
    n = round(5 * T / 1e-4)
    sim.advance(n)
    t = n * 1e-4
    u = sim.get_state().x[1, 0] - 2.0
    # exact: u = A e^{−ζωt}(cos ωd t + ζω/ωd sin ωd t)
    exact = 0.01 * math.exp(-zeta * omega * t) * (math.cos(wd * t) + zeta * omega / wd * math.sin(wd * t))
    # verlet's phase error after N steps ≈ N (ω dt)³/24 rad: here ≈ 2e-4 of the amplitude
    assert u == pytest.approx(exact, abs=1e-3 * 0.01)


def test_wall_bounce_restitution():
    sc = scene(particles=[{"id": "P", "pos": [0, 0.5], "vel": [0, -2.0], "mass": 1.0, "radius": 0.1}],
               walls={"ground": 0.0, "restitution": 0.5})
    m, sim = sim_for(sc, dt=1e-3)
    assert sim.passes[-1] != "solve_collisions" and "solve_walls" in sim.passes
    sim.advance(400)
    v = sim.get_state().v[0]
    assert v[1] == pytest.approx(1.0, rel=1e-12)   # −e·v, no gravity
    assert sim.get_state().x[0, 1] >= 0.1


def random_truss(seed=3, n=12):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4, (n, 2))
    parts = [{"id": f"P{i}", "pos": pos[i].tolist(), "mass": float(rng.uniform(0.5, 2.0))} for i in range(n)]
    parts[0]["support"] = ["x", "y"]
    parts[1]["support"] = ["y"]
    rods, seen = [], set()
    for i in range(n):
        d = np.hypot(*(pos - pos[i]).T)
        for j in np.argsort(d)[1:4]:
            key = (min(i, j), max(i, j))
            if key in seen:
                continue
            seen.add(key)
            rods.append({"id": f"R{len(rods)}", "nodes": [f"P{key[0]}", f"P{key[1]}"],
                         "EA": float(rng.uniform(5e4, 2e5)), "damping": float(rng.uniform(1, 20)),
                         "yield_tension": float(rng.uniform(20, 60)), "yield_compression": float(rng.uniform(20, 60)),
                         "rest_length": float(d[j] * rng.uniform(0.995, 1.005))})
    loads = [{"node": f"P{i}", "force": rng.uniform(-30, 30, 2).tolist(), "ramp": 0.05} for i in range(2, n, 3)]
    return scene(particles=parts, rods=rods, loads=loads, gravity=[0, -9.81])


def test_composition_equals_sum():
    """Forces from each effect alone sum to the forces with all effects (kernels accumulate)."""
    sc = random_truss()
    m = build_model(sc)
    rng = np.random.default_rng(7)
    st = m.state()
    st.x = st.x + rng.normal(0, 2e-3, st.x.shape)
    st.v = rng.normal(0, 0.1, st.v.shape)
    st.t = 0.02

    def total(effects):
        sim = acquire(m, effects=effects, dt=1e-4)
        sim.set_state(st)
        sim.refresh()
        return sim.d.out.f.to_numpy()[:m.n_particles] + sim.d.out.fd.to_numpy()[:m.n_particles]

    all_eff = {"gravity", "loads", "rods", "damping"}
    parts = total({"gravity"}) + total({"loads"}) + total({"rods"}) + \
        (total({"rods", "damping"}) - total({"rods"}))
    together = total(all_eff)
    assert np.abs(parts - together).max() <= 1e-9 * np.abs(together).max()
    assert np.abs(total({"gravity"})).max() > 0 and np.abs(total({"loads"})).max() > 0


def test_passes_follow_the_effects():
    """A rods-only scene compiles no collision pass (its fields do not even exist) and a
    collision-only scene no rod pass."""
    from tests.conftest import load
    m = build_model(load("pratt_bridge.yaml"))
    sim = acquire(m, effects=None, dt=1e-4)
    assert "solve_collisions" not in sim.passes and "solve_walls" not in sim.passes
    assert not hasattr(sim, "pair_i") and not hasattr(sim, "x_prev")
    sim.advance(10)
    m2 = build_model(load("disc_box.yaml"))
    sim2 = acquire(m2, effects=None, dt=1e-3)
    assert "solve_collisions" in sim2.passes and not any("rod" in p for p in sim2.passes)
    assert sim2.passes == ("kick_drift", "solve_collisions", "solve_walls")   # no force stage at all
    assert sim2.d.ctl.n_rods[None] == 0
    sim2.advance(10)
    assert set(sim2.launches) <= {"prime", "advance_fused"}
