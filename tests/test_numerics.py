"""Stable by construction (docs/numerics.md): the divergence located at the step before the
blow-up, `dt: auto` from each integrator's own amplification matrix, taylor2 refused where no
step makes it stable."""
import glob
import json
import math
import os

import numpy as np
import pytest

from engine.run import stability
from engine.model.model import build_model
from engine.run.watch import ENERGY_FACTOR, ENERGY_FLOOR
from engine.model.scene import SceneError, parse_scene
from tests.conftest import load, scene_path, simulate
from tools import cli

EA, M, L0 = 1.0e4, 1.0, 1.0          # rod–mass pair: k = EA/L0, ω = 100 rad/s, 2/ω = 0.02 s
OMEGA = math.sqrt(EA / L0 / M)


def pair_scene(integrator="verlet", damping=0.0, v0=1.0, duration=1.0, dt="auto"):
    return parse_scene({
        "format": "fpm-scene/1", "name": "rod-mass pair",
        "simulation": {"dt": dt, "integrator": integrator, "duration": duration},
        "particles": [{"id": "A", "pos": [0, 0], "support": ["x", "y"]},
                      {"id": "B", "pos": [L0, 0], "vel": [v0, 0], "mass": M, "support": ["y"]}],
        "rods": [{"id": "AB", "nodes": ["A", "B"], "EA": EA * L0, "damping": damping}]}, "pair.yaml")


def pair_steps(integrator, dt, n, v0=1.0):
    """The rod–mass pair stepped in NumPy as the engine steps it (f64): [(x, v)] for steps 0..n."""
    x, v = L0, v0
    acc = lambda x_: -EA * ((abs(x_) - L0) / L0) * math.copysign(1.0, x_) / M
    a, out = acc(x), [(x, v)]
    for _ in range(n):
        if integrator == "verlet":
            v += 0.5 * dt * a
            x += dt * v
            a = acc(x)
            v += 0.5 * dt * a
        else:                                   # taylor2, eq. 1
            x, v = x + dt * v + 0.5 * dt * dt * a, v + dt * a
            a = acc(x)
        out.append((x, v))
    return out


def first_runaway(states):
    """The first step whose mechanical energy exceeds ten times the energy supplied (the
    initial kinetic energy) plus the runner's floor (1e-6 of it: no loads, no gravity)."""
    e0 = 0.5 * M * states[0][1] ** 2
    for n, (x, v) in enumerate(states):
        mech = 0.5 * M * v * v + 0.5 * EA * L0 * ((x - L0) / L0) ** 2
        if mech > ENERGY_FACTOR * e0 + ENERGY_FLOOR * e0:
            return n
    return None


@pytest.mark.parametrize("integrator,factor", [("verlet", 1.2), ("taylor2", None)])
def test_divergence_is_located_at_the_step_before_the_blow_up(integrator, factor):
    """verlet at 1.2 × its limit 2/ω (the amplitude grows 3.5× a step), and undamped taylor2 at
    ω dt = 0.1 (energy × (1 + (ω dt)²/2) a step: about 460 steps to 10×, deep inside the runner's
    check interval). The run's last check sees the blow-up; the replay finds the first step
    whose energy exceeds 10× the energy supplied, the NumPy recurrence of the same scheme says
    which one; the result holds the step before, its time and steps."""
    dt = factor * 2.0 / OMEGA if factor else 0.1 / OMEGA
    model, st, out = simulate(pair_scene(integrator, duration=2000 * dt), dt=dt)
    ref = pair_steps(integrator, dt, 2000)
    n_bad = first_runaway(ref)
    assert n_bad is not None and (n_bad < 5 if factor else n_bad > 300)
    assert out.status == "diverged"
    assert out.steps == n_bad - 1
    assert out.time == pytest.approx((n_bad - 1) * dt, rel=1e-12)
    x, v = ref[n_bad - 1]
    assert out.state.x[1, 0] == pytest.approx(x, rel=1e-9) and out.state.v[1, 0] == pytest.approx(v, rel=1e-9)
    assert f"at step {n_bad} " in out.message and f"at step {n_bad - 1} rod 'AB'" in out.message
    if factor:
        assert "stable dt there 0.02 s" in out.message
    else:
        assert "no stable step (undamped)" in out.message and "undamped" in out.message


def test_fpm_run_of_a_divergence_writes_the_located_state(tmp_path):
    """`fpm run` of the pair at 1.2 × the limit for 60 s (2,500 steps, one check at the end, by
    then the state has overflowed): exit 3, the result file holds the finite state of step 1
    (the energy passes 10× at step 2, as the NumPy recurrence says), never the initial state."""
    import yaml
    scene_file, out_path = tmp_path / "pair.yaml", tmp_path / "r.json"
    scene_file.write_text(yaml.safe_dump({
        "format": "fpm-scene/1", "name": "pair",
        "simulation": {"dt": 0.024, "integrator": "verlet", "duration": 60.0},
        "particles": [{"id": "A", "pos": [0, 0], "support": ["x", "y"]},
                      {"id": "B", "pos": [L0, 0], "vel": [1.0, 0], "mass": M, "support": ["y"]}],
        "rods": [{"id": "AB", "nodes": ["A", "B"], "EA": EA * L0}]}))
    assert first_runaway(pair_steps("verlet", 0.024, 10)) == 2
    assert cli.main(["run", str(scene_file), "-o", str(out_path)]) == 3
    res = json.loads(out_path.read_text())
    assert res["status"] == "diverged" and res["steps"] == 1 and res["time"] == pytest.approx(0.024)
    assert res["particles"]["B"]["pos"][0] == pytest.approx(L0 + 0.024, rel=1e-12)
    assert "at step 2 " in res["message"] and "rod 'AB'" in res["message"]


# -- dt: auto per integrator ----------------------------------------------------------------
def amplification(integrator, omega, c, dt):
    """The step matrix of the damped oscillator u'' = −ω²u − c·u' built by stepping the basis
    vectors (u, v) = (1, 0) and (0, 1) through each scheme as written in engine/core/integrators.py
    (verlet: damping at the half-step velocity; euler: at v_n; taylor2: a at step n)."""
    def step(u, v):
        if integrator == "verlet":          # the state carries a_n = −ω²u_n − c·v_{n−1/2}: use
            vh = v + dt * (-omega ** 2 * u - c * v)          # (u, v_{n-1/2}) as the state
            return u + dt * vh, vh
        if integrator == "euler":
            v1 = v + dt * (-omega ** 2 * u - c * v)
            return u + dt * v1, v1
        a = -omega ** 2 * u - c * v
        return u + dt * v + 0.5 * dt * dt * a, v + dt * a
    cols = [step(1.0, 0.0), step(0.0, 1.0)]
    return np.array([[cols[0][0], cols[1][0]], [cols[0][1], cols[1][1]]])


@pytest.mark.parametrize("integrator", ["verlet", "euler", "taylor2"])
def test_auto_limit_is_the_amplification_matrix_edge(integrator):
    """For damping ratios 0.01–2, the closed-form limit (stability.oscillator_limit) is where the
    spectral radius of the scheme's own step matrix crosses 1: ≤ 1 at 0.999× it, > 1 at 1.001×."""
    for xi in (0.01, 0.06, 0.3, 0.5, 0.9, 2.0):
        c = 2 * xi * OMEGA
        lim = float(stability.oscillator_limit(integrator, OMEGA ** 2, c))
        rho = lambda f: max(abs(np.linalg.eigvals(amplification(integrator, OMEGA, c, f * lim))))
        assert rho(0.999) <= 1 + 1e-12 and rho(1.001) > 1, (integrator, xi)
    assert float(stability.oscillator_limit("taylor2", OMEGA ** 2, 0.0)) == 0.0


def test_taylor2_auto_dt_follows_the_damping():
    """On a damped rod–mass pair taylor2's auto step is SAFETY × min(2c/ω², 2/c) (c = C/m), and
    the engine at 0.98× / 1.02× that limit decays / grows."""
    C = 2 * 0.06 * OMEGA * M
    sc = pair_scene("taylor2", damping=C)
    model = build_model(sc)
    lim = min(2 * (C / M) / OMEGA ** 2, 2 / (C / M))
    assert stability.auto_dt(model, frozenset({"rods", "damping"}), 1.0, "taylor2") == \
        pytest.approx(stability.SAFETY * lim, rel=1e-12)
    assert stability.auto_dt(model, frozenset({"rods", "damping"}), 1.0, "verlet") > 3 * lim   # ζ = 0.06: 3.9×
    for f, grows in ((0.98, False), (1.02, True)):
        _, _, out = simulate(sc, dt=f * lim, duration=3000 * f * lim)
        e = out.energy["kinetic"] + out.energy["strain"]
        assert (e > 0.5 * M) == grows, (f, e)


def test_taylor2_without_damping_is_refused_before_it_starts(tmp_path, capsys):
    """No step makes taylor2 stable on an undamped rod: `dt: auto` refuses the run (exit 2, one
    line naming the rod, no result file); a fixed dt runs with a warning naming it."""
    with pytest.raises(SceneError, match=r"rod 'AB' .*undamped"):
        simulate(pair_scene("taylor2"))
    _, st, _ = simulate(pair_scene("taylor2", duration=0.01), dt=1e-3)
    assert any("no stable time step" in w and "'AB'" in w for w in st.warnings)
    scene = tmp_path / "undamped.yaml"
    scene.write_text(open(scene_path("two_bar.yaml")).read().replace("damping: 5.0e3, ", ""))
    out = tmp_path / "r.json"
    assert cli.main(["run", str(scene), "--integrator", "taylor2", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rod 'AC'" in err[0] and "taylor2" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("name", ["two_bar.yaml", "tripod.yaml"])
def test_taylor2_at_auto_reaches_the_statics(name):
    """The paper's scheme at `dt: auto` on the scenes it used to diverge on: equilibrium at
    taylor2's own step, the rod forces those of verlet's run to within the tolerance (1e-7 of
    the load, ×10), and of the linear direct stiffness solver to within the geometric
    nonlinearity (the tripod's apex moves 1e-4 of the leg: 1.1e-4 on AD)."""
    from engine.analysis import statics
    model, st, out = simulate(name, integrator="taylor2")
    assert out.status == "equilibrium", out.message
    assert st.dt == pytest.approx(stability.SAFETY * stability.critical_dt(model, st.effects, "taylor2").dt)
    _, st_v, ref = simulate(name)
    assert st.dt < st_v.dt / 5                    # ζ ≈ 0.06 and 0.03: the step follows the damping
    scale = model.load_scale()
    assert out.derived["rod_force"] == pytest.approx(ref.derived["rod_force"], abs=1e-6 * scale)
    exact = statics.solve(model)["N"]
    assert out.derived["rod_force"] == pytest.approx(exact, rel=2e-4)


# -- the energy ledger with contacts ------------------------------------------------------------
def balls_in_a_box(restitution=0.7, walls=0.8, n=6, integrator="verlet"):
    """n × n discs (r = 0.2 m, 1 kg) with random velocities under gravity in a 6 m box."""
    rng = np.random.default_rng(1)
    parts = [{"id": f"b{i}_{j}", "pos": [-2.0 + 0.7 * i + 0.05 * float(rng.standard_normal()), -2.0 + 0.7 * j],
              "vel": [float(rng.standard_normal()), float(rng.standard_normal())], "mass": 1.0, "radius": 0.2}
             for i in range(n) for j in range(n)]
    return parse_scene({"format": "fpm-scene/1", "name": "balls in a box",
                        "simulation": {"dt": "auto", "integrator": "verlet", "duration": 6.0},
                        "gravity": [0, -9.81], "particles": parts,
                        "collisions": {"restitution": restitution},
                        "walls": {"box": [-3, -3, 3, 3], "restitution": walls}}, "box.yaml")


def ball_on_a_truss():
    """An 800 kg ball (r = 0.3 m) dropped 2 m onto the top node U2 of the Pratt bridge (its nodes
    given r = 0.1 m), restitution 0.5, gravity on everything, 3 s."""
    import yaml
    doc = yaml.safe_load(open(scene_path("pratt_bridge.yaml")))
    doc.update(name="ball on a truss", gravity=[0, -9.81], collisions={"restitution": 0.5},
               simulation={"dt": "auto", "integrator": "verlet", "duration": 3.0})
    doc.pop("loads")
    for p in doc["particles"]:
        p["radius"] = 0.1
    doc["particles"].append({"id": "ball", "pos": [8.0, 6.4], "mass": 800.0, "radius": 0.3})
    return parse_scene(doc, "ball_truss.yaml")


def cradle(restitution):
    import yaml
    doc = yaml.safe_load(open(scene_path("newtons_cradle.yaml")))
    doc["collisions"] = {"restitution": restitution}
    return parse_scene(doc, "cradle.yaml")


@pytest.mark.parametrize("make,integrator,rel", [
    (lambda: cradle(0.5), "verlet", 1e-4),          # measured 1.4e-5
    (lambda: cradle(0.5), "euler", 1e-3),           # measured 1.2e-4
    (balls_in_a_box, "verlet", 1e-9),               # measured 3e-14
    (balls_in_a_box, "taylor2", 1e-9),              # measured 2e-14
    (balls_in_a_box, "euler", 1e-3),                # measured 1.5e-4
    (ball_on_a_truss, "verlet", 1e-2),              # measured 7.9e-3 (see below)
    (ball_on_a_truss, "euler", 1e-2),               # measured 3.1e-3
])
def test_the_ledger_closes_with_contacts(make, integrator, rel):
    """kinetic + strain + dissipated (damping, plastic, contacts) = initial energy +
    work_external within 1% of the largest term. The contacts' term is the energy each
    resolution removed (restitution and the overlap removal's change of gravity potential and
    rod strain). Free discs: exact to round-off (velocity Verlet is exact in free fall, each
    contact's change is counted at the velocity the step ends with; for symplectic Euler at
    v + a·dt/2, its free-fall energy). With rods, Verlet's closing kick uses the new acceleration
    where the count used the old one: the ball on the truss closes to 0.79% at dt: auto. (taylor2
    is left out where rods are damped: the scheme itself gains energy, see docs/numerics.md.)
    The result file and the window use this same rule (engine.run.result.balance_error)."""
    from engine.run.result import balance_error, build_result
    scene = make()
    model, st, out = simulate(scene, integrator=integrator)
    e = out.energy
    assert e["dissipated_contacts"] > 0.05 * (e["work_loads"] - e["gravity_potential"] + e["initial"])
    assert abs(balance_error(e)) < rel
    res = build_result(model, st, out, scene.name)["energy"]
    lhs = res["kinetic"] + res["strain"] + res["dissipated_damping"] + res["dissipated_plastic"] + \
        res["dissipated_contacts"]
    assert lhs == pytest.approx(e["initial"] + res["work_external"], rel=rel)


def test_elastic_contacts_dissipate_nothing():
    """Cr = 1 at discs and walls: the contacts' term is round-off (the shipped disc box: kinetic
    energy conserved to 1e-9 of itself; its contacts' term below that)."""
    model, st, out = simulate("disc_box.yaml", duration=2.0)
    e = out.energy
    assert abs(e["dissipated_contacts"]) < 1e-9 * e["initial"]
    assert e["kinetic"] == pytest.approx(e["initial"], rel=1e-9)


# -- a stable step that follows the geometry ------------------------------------------------------
def von_mises(h, factor, C=20.0, integrator="verlet"):
    """The two-bar von Mises truss: half-span 1 m, rise h, EA = 1e6 N, light damping, a 1 kg apex
    held in x; the load ramps over 1 s to `factor` × the limit load 2·EA·u*(1/L* − 1/L0)."""
    a, EA = 1.0, 1.0e6
    L0 = math.hypot(a, h)
    Ls = (a * a * L0) ** (1 / 3)
    us = math.sqrt(Ls * Ls - a * a)
    P = 2 * EA * us * (1 / Ls - 1 / L0)
    return parse_scene({
        "format": "fpm-scene/1", "name": f"von Mises h={h} {factor}x",
        "simulation": {"dt": "auto", "integrator": integrator, "duration": 3.0},
        "materials": {"bar": {"EA": EA, "damping": C}},
        "particles": [{"id": "A", "pos": [-a, 0], "support": ["x", "y"]},
                      {"id": "B", "pos": [a, 0], "support": ["x", "y"]},
                      {"id": "C", "pos": [0, h], "mass": 1.0, "support": ["x"]}],
        "rods": [{"id": "AC", "nodes": ["A", "C"], "material": "bar"},
                 {"id": "BC", "nodes": ["B", "C"], "material": "bar"}],
        "loads": [{"node": "C", "force": [0, -factor * P], "ramp": 1.0}]}, "von_mises.yaml")


@pytest.mark.parametrize("h", [0.05, 0.1, 0.2, 0.3])
def test_snap_through_lowers_dt_and_does_not_diverge(h):
    """At the initial geometry the apex's stiffness is 2·EA/L·sin²θ; as it snaps the rods rotate
    and it grows (up to 2·EA/L): the step set once at t = 0 diverged on all 16 of h/a 0.05–0.3 ×
    loads 1, 1.5, 2, 3 × the limit load (measured with the watch off, as below for one). The run
    re-evaluates the limit at the rods' current directions, lowers dt with a warning naming the
    time, the rod and both steps, and none diverges."""
    for factor in (1.0, 2.0, 3.0):
        model, st, out = simulate(von_mises(h, factor))
        assert out.status == "completed", (h, factor, out.message)
        lowered = [w for w in out.warnings if "dt lowered from" in w]
        assert lowered and "the geometry stiffened rod" in lowered[0]
        first = stability.auto_dt(model, st.effects, 3.0)
        assert st.dt == first and out.dt < first / 1.5    # the result reports the step it ended with
        assert out.dt <= stability.SAFETY * stability.critical_dt(model, st.effects, "verlet", out.state.x).dt / \
            stability.GEO_TRIGGER * (1 + 1e-12)


def test_without_the_geometry_watch_the_snap_through_diverges(monkeypatch):
    monkeypatch.setattr(stability, "GEO_TRIGGER", math.inf)
    _, st, out = simulate(von_mises(0.1, 2.0))
    assert out.status == "diverged" and not any("lowered" in w for w in out.warnings)


def test_the_watch_is_off_on_the_shipped_scenes():
    """No rotation can destabilise the shipped scenes at their auto step (dt within GEO_TRIGGER
    of the direction-free bound): the watch is off there, their results are untouched."""
    import glob
    import os
    from engine.model.effects import infer_effects
    for path in glob.glob(scene_path("*.yaml")):
        sc = load(os.path.basename(path))
        m = build_model(sc)
        eff = infer_effects(m, sc.effects)
        for integ in ("verlet", "euler", "taylor2"):
            try:
                dt = stability.auto_dt(m, eff, sc.duration, integ)
            except stability.NoStableStep:
                continue
            assert not stability.GeometryWatch(m, eff, integ, dt).active, (path, integ)


# -- not at rest yet ------------------------------------------------------------------------------
def test_a_run_that_ends_before_equilibrium_says_so_with_the_numbers():
    """The Pratt bridge cut at 1 s of the 4.4 s it needs (verlet, stop: equilibrium): status
    completed, and a warning with the slowest mode's ζ (the rods' damping projected on the
    undamped modes) and the time its residual would need at e^(−ζωt). That estimate, from
    t = 1 s, lands within 25% of when the full run reaches equilibrium (measured 4.32 s against
    4.42 s). A run that reaches equilibrium carries no such warning."""
    import re
    _, st_full, full = simulate("pratt_bridge.yaml")
    assert full.status == "equilibrium" and not full.warnings
    model, st, out = simulate("pratt_bridge.yaml", duration=1.0)
    assert out.status == "completed"
    w = [w for w in out.warnings if w.startswith("not at rest yet")]
    assert len(w) == 1 and "raise damping or use mode: static" in w[0]
    zeta, w_, rate = stability.slowest_mode(model, st.effects)
    assert f"ζ ≈ {zeta:.2g}" in w[0]
    need = float(re.search(r"would need about ([0-9.e+-]+) s more", w[0]).group(1))
    assert out.time + need == pytest.approx(full.time, rel=0.25)


# -- static mode is the fast way ------------------------------------------------------------------
def space_cantilever():
    """A 3D cantilever space truss: 6 square sections (1 m × 1 m, 1 m apart) of 4 nodes, the
    first fully supported; rings, a section diagonal, longitudinals and one diagonal per side
    face per bay: 24 particles, 65 rods; 2 × 10 kN down at the tip, light damping."""
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    pid = lambda s, c: f"n{s}_{c}"
    parts = [dict(id=pid(s, c), pos=[float(s), float(y), float(z)], **({"support": ["x", "y", "z"]} if s == 0 else {}))
             for s in range(6) for c, (y, z) in enumerate(corners)]
    pairs = [(pid(s, c), pid(s, (c + 1) % 4)) for s in range(1, 6) for c in range(4)]
    pairs += [(pid(s, 0), pid(s, 2)) for s in range(1, 6)]
    pairs += [(pid(s, c), pid(s + 1, c)) for s in range(5) for c in range(4)]
    pairs += [(pid(s, c), pid(s + 1, (c + 1) % 4)) for s in range(5) for c in range(4)]
    rods = [{"id": f"{a}-{b}", "nodes": [a, b], "material": "steel"} for a, b in pairs]
    return parse_scene({
        "format": "fpm-scene/1", "name": "space cantilever", "dimension": 3,
        "simulation": {"dt": "auto", "integrator": "verlet", "duration": 200.0, "stop": "equilibrium",
                       "tolerance": 1.0e-8},
        "materials": {"steel": {"EA": 2.0e8, "damping": 2.0e3, "mass_per_length": 7.85}},
        "particles": parts, "rods": rods,
        "loads": [{"node": pid(5, 2), "force": [0.0, 0.0, -1.0e4]},
                  {"node": pid(5, 3), "force": [0.0, 0.0, -1.0e4]}]}, "space_cantilever.yaml")


STATIC_CASES = ["two_bar.yaml", "tripod.yaml", "pratt_bridge.yaml", "space_frame_roof.yaml",
                "transmission_tower.yaml", "geodesic_dome.yaml", "hyperstatic_square.yaml",
                pytest.param("space_cantilever", marks=pytest.mark.heavy)]   # 1.07e6 dynamic steps


@pytest.mark.parametrize("name", STATIC_CASES)
def test_static_mode_takes_five_times_fewer_steps(name):
    """mode: static against mode: dynamic at the same tolerance, to `equilibrium` on every
    shipped truss at rest under its loads (2D and 3D, elastic and elastic–plastic) and on a 3D
    space cantilever. Measured steps dynamic / static (ratio): two_bar 272 / 22 (12), tripod
    3,432 / 22 (156), pratt_bridge 10,896 / 22 (495), space_frame_roof 15,796 / 23 (687),
    transmission_tower 30,159 / 23 (1,311), geodesic_dome 18,252 / 2,069 (8.8, 100 load
    increments: it yields), hyperstatic_square 15,029 / 1,262 (11.9, plastic), space cantilever
    1,069,913 / 25. Before the linear predictor: 2.8, 21, 35, 18.5, 42, 0.7, 1.2 and 814. The
    static answer is the dynamic one (to the tolerance's order) and, when elastic, the direct
    stiffness solver's up to the geometric nonlinearity."""
    from engine.analysis import statics
    scene = space_cantilever() if name == "space_cantilever" else load(name)
    scene.stop = "equilibrium"
    model, _, dyn = simulate(scene)
    scene.mode = "static"
    _, _, sta = simulate(scene)
    assert dyn.status == sta.status == "equilibrium", (dyn.message, sta.message)
    assert sta.steps * 5 <= dyn.steps, (dyn.steps, sta.steps)
    f_d, f_s = dyn.derived["rod_force"], sta.derived["rod_force"]
    assert f_s == pytest.approx(f_d, abs=1e-3 * np.abs(f_d).max())
    if not model.has_yield:
        assert f_s == pytest.approx(statics.solve(model)["N"], abs=2e-3 * np.abs(f_d).max())


# -- the hard-case battery --------------------------------------------------------------------------
SHIPPED = sorted(os.path.basename(p) for p in glob.glob(scene_path("*.yaml")))


def run_or_refusal(scene, **kw):
    try:
        return simulate(scene, **kw), None
    except SceneError as e:
        return None, str(e)


@pytest.mark.heavy          # the battery (make test-heavy; CI runs both tiers)
@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scene_at_auto_with_every_integrator(name):
    """dt: auto with verlet, euler and taylor2 on every shipped scene: none diverges, none is
    refused (they all damp their rods), every state finite. Measured: 19 scenes × 3 = 57 runs,
    0 diverged, 0 refused (before: taylor2 diverged on two_bar, tripod, newtons_cradle)."""
    for integrator in ("verlet", "euler", "taylor2"):
        scene = load(name)
        if scene.mode == "static" and integrator != "verlet":
            continue
        got, refused = run_or_refusal(scene, integrator=integrator)
        if integrator == "taylor2" and build_model(scene).beams is not None:   # frames: refused,
            assert refused and "bending modes of beams" in refused          # with the reason
            continue
        assert refused is None, (name, integrator, refused)
        _, st, out = got
        assert out.status != "diverged", (name, integrator, out.message)
        assert np.isfinite(out.state.x).all() and np.isfinite(out.state.v).all()


def truss_doc(**over):
    doc = {"format": "fpm-scene/1", "name": "hard case",
           "simulation": {"dt": "auto", "integrator": "verlet", "duration": 0.2}}
    doc.update(over)
    return doc


@pytest.mark.heavy
@pytest.mark.parametrize("integrator", ["verlet", "euler", "taylor2"])
def test_ea_ratio_of_a_million_in_one_truss(integrator):
    """The Pratt bridge with one diagonal 1e6 × stiffer (EA 2e15 N beside 2e9 N, the damping
    scaled with it): dt: auto follows the stiff rod, the run stays finite, its ledger closes
    (verlet), and static mode reaches the direct stiffness answer."""
    import yaml
    from engine.analysis import statics
    doc = yaml.safe_load(open(scene_path("pratt_bridge.yaml")))
    doc["simulation"].update(duration=0.02, integrator=integrator)
    doc["rods"][11].update(EA=2.0e15, damping=1.0e11)
    scene = parse_scene(doc, "stiff_diagonal.yaml")
    model, st, out = simulate(scene)
    assert out.status != "diverged", out.message
    assert np.isfinite(out.state.x).all()
    assert st.dt < 1e-5                                   # 406 µs for the plain bridge
    if integrator == "verlet":
        from engine.run.result import balance_error
        assert abs(balance_error(out.energy)) < 1e-2
        scene.mode = "static"
        _, _, sta = simulate(scene)
        assert sta.status == "equilibrium"
        exact = statics.solve(model)["N"]
        assert sta.derived["rod_force"] == pytest.approx(exact, abs=2e-4 * np.abs(exact).max())   # geometry: 7e-5


@pytest.mark.heavy
def test_light_node_on_stiff_rods_beside_a_heavy_node():
    """A 1 kg node on 1e9 N rods beside a 1e4 kg node (a hanging pair under gravity, damped):
    the step is set by the light node (2/ω with ω² from 2e9 N/m over 1 kg), nothing diverges, with
    every integrator, and the heavy node (ζ ≈ 0.02, not at rest after 0.5 s) stays within the
    step-load envelope 0 … 2 × its static sag."""
    from engine.analysis import statics
    doc = truss_doc(gravity=[0, -9.81], particles=[
        {"id": "S", "pos": [0, 0], "support": ["x", "y"]},
        {"id": "a", "pos": [0, -1], "mass": 1.0, "support": ["x"]},
        {"id": "b", "pos": [0, -2], "mass": 1.0e4, "support": ["x"]}],
        rods=[{"id": "Sa", "nodes": ["S", "a"], "EA": 1.0e9, "damping": 1.0e5},
              {"id": "ab", "nodes": ["a", "b"], "EA": 1.0e9, "damping": 1.0e5}])
    doc["simulation"].update(duration=0.5, stop="equilibrium", tolerance=1e-6)
    for integrator in ("verlet", "euler", "taylor2"):
        model, st, out = simulate(parse_scene(doc, "light_heavy.yaml"), integrator=integrator)
        assert out.status in ("equilibrium", "completed"), out.message
        assert st.dt <= stability.SAFETY * 2 / math.sqrt(2 * 1e9 / 1.0) * (1 + 1e-12)
        u = out.state.x[2, 1] - model.x0[2, 1]
        us = statics.solve(model)["u"][2, 1]
        assert -0.01 <= u / us <= 2.01, (integrator, u / us)


@pytest.mark.heavy
def test_an_impact_faster_than_a_radius_per_naive_step():
    """A 1 kg disc (r = 0.02 m) at 200 m/s at a truss node (r = 0.02 m): the rods alone would
    allow a step in which the disc moves 0.06 m, 3 radii; dt: auto takes the contacts' step
    (0.2 r per step), the disc bounces back, nothing diverges."""
    doc = truss_doc(particles=[
        {"id": "A", "pos": [0, 0], "support": ["x", "y"]},
        {"id": "B", "pos": [2, 0], "support": ["x", "y"]},
        {"id": "C", "pos": [1, 1], "radius": 0.02},
        {"id": "ball", "pos": [1, 1.5], "vel": [0, -200.0], "mass": 1.0, "radius": 0.02}],
        rods=[{"id": "AC", "nodes": ["A", "C"], "EA": 2.0e8, "damping": 5.0e3, "mass_per_length": 7.85},
              {"id": "BC", "nodes": ["B", "C"], "EA": 2.0e8, "damping": 5.0e3, "mass_per_length": 7.85}],
        collisions={"restitution": 0.5})
    doc["simulation"].update(duration=0.01)
    scene = parse_scene(doc, "impact.yaml")
    model = build_model(scene)
    from engine.model.effects import infer_effects
    eff = infer_effects(model, scene.effects)
    rods_only = stability.SAFETY * stability.critical_dt(model, eff).dt
    assert 200.0 * rods_only > 0.02                      # the naive step tunnels
    for integrator in ("verlet", "euler"):
        _, st, out = simulate(scene, integrator=integrator)
        assert 200.0 * st.dt <= 0.2 * 0.02 * (1 + 1e-9)
        assert out.status == "completed", out.message
        assert out.state.v[3, 1] > 0                      # bounced: it did not pass through C


@pytest.mark.heavy
def test_a_hundred_rod_chain_released_from_the_horizontal():
    """A 100-rod chain (10 m, 101 particles, first one pinned) released straight out sideways
    under gravity: large rotations everywhere; with every integrator dt: auto keeps it finite,
    no rod stretched beyond 1% (the rods are stiff), the end has fallen."""
    n = 100
    parts = [{"id": "p0", "pos": [0, 0], "support": ["x", "y"]}] + \
        [{"id": f"p{k}", "pos": [0.1 * k, 0]} for k in range(1, n + 1)]
    rods = [{"id": f"r{k}", "nodes": [f"p{k}", f"p{k + 1}"], "EA": 1.0e6, "damping": 50.0,
             "mass_per_length": 1.0} for k in range(n)]
    doc = truss_doc(gravity=[0, -9.81], particles=parts, rods=rods)
    doc["simulation"].update(duration=1.0)
    for integrator in ("verlet", "euler", "taylor2"):
        model, st, out = simulate(parse_scene(doc, "chain.yaml"), integrator=integrator)
        assert out.status == "completed", (integrator, out.message)
        from engine.run.result import rod_geometry
        assert np.abs(rod_geometry(model, out.state.x)[1]).max() < 1e-2
        assert out.state.x[-1, 1] < -3.0


HARD = sorted(os.path.basename(p) for p in glob.glob(scene_path("hard/*.yaml")))
REFUSED = {("stiff_tiny_mass.yaml", "taylor2")}       # an undamped rod (near_mechanism is static)


@pytest.mark.heavy
def test_the_hard_scenes_with_every_integrator():
    """scenes/hard × verlet, euler, taylor2 at dt: auto (the static-mode one once): 19 runs.
    taylor2 is refused up front on the one with an undamped rod (naming it); the other 18 run
    without diverging (the collapse scene collapses: physics, exit 0)."""
    for name in HARD:
        for integrator in ("verlet", "euler", "taylor2"):
            scene = load("hard/" + name)
            if scene.mode == "static" and integrator != "verlet":
                continue
            got, refused = run_or_refusal(scene, integrator=integrator)
            if (name, integrator) in REFUSED:
                assert refused and "undamped" in refused and "rod '" in refused, (name, refused)
                continue
            assert refused is None, (name, integrator, refused)
            _, st, out = got
            assert out.status != "diverged", (name, integrator, out.message)
