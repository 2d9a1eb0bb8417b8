"""Integrator orders and energy behaviour on the rod–mass oscillator, the stable-dt bound, and
the hard cases in scenes/hard (stable, or stopped with the right diagnosis, never NaN)."""
import json
import math

import numpy as np
import pytest

from engine.run import stability
from engine.analysis import statics
from engine.model.model import build_model
from engine.model.scene import parse_scene
from engine.core.pool import acquire      # a kept, compiled Simulation re-filled (engine/core/pool.py)
from tests.conftest import load, scene_path, simulate
from tests.test_effects import random_truss
from tools import cli

K, M, L = 1.0e4, 1.0, 1.0          # oscillator: rod EA/L = K, free mass M along x
OMEGA = math.sqrt(K / M)


def oscillator_model(damping=0.0):
    doc = {"format": "fpm-scene/1", "particles": [
        {"id": "A", "pos": [0, 0], "support": ["x", "y"]},
        {"id": "B", "pos": [L, 0], "mass": M, "support": ["y"]}],
        "rods": [{"id": "AB", "nodes": ["A", "B"], "EA": K * L, "damping": damping}]}
    return build_model(parse_scene(doc, "osc.yaml"))


def oscillate(integrator, dt, periods=4.25, amp=1e-4):
    m = oscillator_model()
    sim = acquire(m, integrator=integrator, dt=dt)
    st = m.state()
    st.x[1, 0] = L + amp
    sim.set_state(st)
    n = round(periods * 2 * math.pi / OMEGA / dt)
    sim.advance(n)
    s = sim.get_state()
    t = n * dt
    err = abs(s.x[1, 0] - L - amp * math.cos(OMEGA * t)) / amp
    energy = 0.5 * M * s.v[1, 0] ** 2 + 0.5 * K * (s.x[1, 0] - L) ** 2
    return err, energy / (0.5 * K * amp ** 2), n


@pytest.mark.parametrize("integrator,order", [("verlet", 2), ("euler", 1)])
def test_observed_order(integrator, order):
    """Halving dt divides the phase error by 2^order (to within 15%); measured at 4.25 periods,
    where sin(ωt) = 1 and the error is the phase error."""
    dt0 = 0.02 / OMEGA
    e1, _, _ = oscillate(integrator, dt0)
    e2, _, _ = oscillate(integrator, dt0 / 2)
    e3, _, _ = oscillate(integrator, dt0 / 4)
    p1, p2 = math.log2(e1 / e2), math.log2(e2 / e3)
    assert p1 == pytest.approx(order, rel=0.15) and p2 == pytest.approx(order, rel=0.15)


def test_taylor2_energy_growth():
    """Eq. 1 on x'' = −ω²x: in (ωx, v) the step is [[1 − w²/2, w], [−w, 1]], w = ω dt, whose
    determinant 1 + w²/2 is the energy growth per step (amplitude × √(1 + w²/2)). The energy
    wobbles within a period, so the growth rate is the slope of ln E fitted over the run."""
    wdt = 0.05
    m = oscillator_model()
    sim = acquire(m, integrator="taylor2", dt=wdt / OMEGA)
    st = m.state()
    st.x[1, 0] = L + 1e-4
    sim.set_state(st)
    logs = []
    for _ in range(800):
        sim.advance(1)
        s_ = sim.get_state()
        logs.append(math.log(0.5 * M * s_.v[1, 0] ** 2 + 0.5 * K * (s_.x[1, 0] - L) ** 2))
    slope = np.polyfit(np.arange(len(logs)), logs, 1)[0]
    assert slope == pytest.approx(math.log(1 + wdt ** 2 / 2), rel=2e-2)
    _, ratio_v, _ = oscillate("verlet", wdt / OMEGA, periods=5)
    assert ratio_v == pytest.approx(1.0, abs=2e-3)      # verlet: bounded energy error


def test_stable_dt_bound_is_safe_and_tight():
    """The bound never exceeds 2/ω_max (ω_max from the eigenvalues) and is exact for a rod–mass pair."""
    for m in (oscillator_model(), build_model(load("pratt_bridge.yaml")), build_model(load("hyperstatic_square.yaml")),
              build_model(random_truss())):
        Kg = statics.stiffness(m)
        free = ~m.support.reshape(-1)
        Mv = np.repeat(m.mass, 2)[free]
        A = Kg[np.ix_(free, free)] / np.sqrt(np.outer(Mv, Mv))
        dt_true = 2 / math.sqrt(np.linalg.eigvalsh(A).max())
        bound = stability.critical_dt(m.with_changes(damping=np.zeros(m.n_rods)), {"rods"}).dt
        assert bound <= dt_true * (1 + 1e-12)
    assert stability.critical_dt(oscillator_model(), {"rods"}).dt == pytest.approx(2 / OMEGA, rel=1e-12)


def test_verlet_unstable_just_above_the_bound():
    m = oscillator_model()
    dt_c = 2 / OMEGA
    for f, stable in ((0.99, True), (1.01, False)):
        sim = acquire(m, integrator="verlet", dt=f * dt_c)
        st = m.state()
        st.x[1, 0] = L + 1e-4
        sim.set_state(st)
        sim.advance(3000)
        amp = abs(sim.get_state().x[1, 0] - L)
        assert (amp < 1e-3) == stable


def test_stiff_tiny_mass(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert cli.main(["run", scene_path("hard/stiff_tiny_mass.yaml"), "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["dt"] == pytest.approx(0.5 * 2 / math.sqrt(1e12 / 1e-3), rel=1e-9)
    u = res["particles"]["B"]["displacement"][0]
    assert 0 < u < 2.1 * 1e3 / 1e12         # undamped: oscillates between 0 and 2·F/k
    code = cli.main(["run", scene_path("hard/stiff_tiny_mass.yaml"), "--dt", "6.4e-8", "-o", str(out)])
    assert code == 3
    res = json.loads(out.read_text())
    assert res["status"] == "diverged" and "too large for rod 'AB'" in res["message"]
    assert "6.32e-08" in res["message"]


@pytest.mark.parametrize("name,ratio", [("hard/mass_ratio_1e4.yaml", 1e4), ("hard/mass_ratio_1e8.yaml", 1e8)])
def test_extreme_mass_ratios(name, ratio):
    m, st, out = simulate(name)
    v = out.state.v[:, 0]
    e1, e2 = (1 - ratio) / (1 + ratio) * 5.0, 2 / (1 + ratio) * 5.0
    assert v[0] == pytest.approx(e1, rel=1e-12) and v[1] == pytest.approx(e2, rel=1e-9)
    p0, k0 = 5.0, 12.5
    assert m.mass @ v == pytest.approx(p0, rel=1e-12)
    assert 0.5 * m.mass @ v ** 2 == pytest.approx(k0, rel=1e-9)


def test_tunnelling_prevented_by_auto_dt(capsys):
    m, st, out = simulate("hard/tunnelling.yaml")
    assert out.state.v[0, 0] == pytest.approx(-50.0) and out.state.v[1, 0] == pytest.approx(50.0)
    m, st, out = simulate("hard/tunnelling.yaml", dt=1e-3)
    assert any("tunnel" in w for w in st.warnings)
    assert out.state.v[0, 0] == pytest.approx(50.0)   # the naive step let them pass through


def test_mechanism_after_yield_is_reported(tmp_path):
    out = tmp_path / "r.json"
    # a collapse, not a divergence (docs/numerics.md): exit 0, status collapsed, CD named first
    assert cli.main(["run", scene_path("hard/mechanism_after_yield.yaml"), "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["status"] == "collapsed" and "mechanism" in res["message"] and "rods CD, then" in res["message"]
    assert all(math.isfinite(c) for p in res["particles"].values() for c in p["pos"])


def test_von_mises_snap_through():
    """Load ramped slowly past the limit load: the apex snaps to the inverted branch, and the load
    at which it starts to run (velocity > 10× the quasi-static creep) is the limit load within 1%."""
    a, h, EA = 1.0, 0.1, 1.0e6
    L0 = math.hypot(a, h)
    Ls = (a * a * L0) ** (1 / 3)
    us = math.sqrt(Ls * Ls - a * a)
    P_lim = 2 * EA * us * (1 / Ls - 1 / L0)
    m, st, out = simulate("hard/von_mises_arch.yaml")
    assert out.status == "completed"
    hist = np.array(out.history)
    t, vy = hist[:, 0], -hist[:, 4]
    P = 600.0 * np.minimum(t / 60.0, 1.0)
    creep = np.median(np.abs(vy[(P > 50) & (P < 300)]))
    k = np.flatnonzero(vy > 10 * creep + 1e-3)[0]
    assert P[k] == pytest.approx(P_lim, rel=1e-2)
    assert out.state.x[2, 1] < -h * 0.9       # on the inverted branch
    assert np.isfinite(out.state.x).all()


def test_near_mechanism_reaches_direct_stiffness():
    m, st, out = simulate("hard/near_mechanism.yaml")
    assert out.status == "equilibrium"
    exact = statics.solve(m)
    u = out.state.x - m.x0
    assert np.abs(u - exact["u"]).max() <= 1e-3 * np.abs(exact["u"]).max()


def test_static_mode_is_faster_than_viscous_damping():
    """Dynamic relaxation (kinetic damping, fictitious masses) reaches the same equilibrium in far
    fewer steps than the physical damping."""
    scene = load("pratt_bridge.yaml")
    m, st_v, out_v = simulate(scene)
    scene.mode = "static"
    m2, st_s, out_s = simulate(scene)
    assert out_s.status == out_v.status == "equilibrium"
    assert out_s.steps * 5 < out_v.steps
    assert out_s.derived["rod_force"] == pytest.approx(statics.solve(m)["N"], rel=1e-4, abs=1e-3 * 26e3)



def test_f32_work_of_the_loads_does_not_drift_at_rest():
    """The hyperstatic square in f32 at dt = 0.1 × the stable limit, 4 s (at rest after ~2 s).
    The loads' work was summed as F·v·dt: once round-off froze the positions (x + v·dt rounds to
    x) it kept counting a velocity that moved nothing: at 4 s the work read 219 J instead of
    630 J, and a longer run ended "diverged" at t = 7.1 s (the code before, run here). By displacement
    (forces.work_of) it stays the f64 run's work within the f32 run's own error: its residual
    floor (29.4 N, its warning) against the 260 kN load is 1.1e-4, and the plastic flow during
    the ramp, which f32 round-off also moves, gets 10× that: rel = 1e-3 (measured: 2.0e-4)."""
    _, _, ref = simulate("hyperstatic_square.yaml", dt=2.7e-5)       # f64: equilibrium at ~2 s
    _, _, out = simulate("hyperstatic_square.yaml", precision="f32", dt=2.7e-5, duration=4.0)
    assert ref.status == "equilibrium"
    assert out.status == "completed", out.message
    assert out.energy["work_loads"] == pytest.approx(ref.energy["work_loads"], rel=1e-3)
