"""`fpm accuracy`: the orders in its table, honest wall times, a recommendation that meets its
claim when rerun through `fpm run`'s path, the energy balance of the oscillator, bad input.

One set of engines (verlet, euler, taylor2 in f64, sized for every problem here) serves all
the tests of this file, so kernels compile three times in all."""
import math
import time

import numpy as np
import pytest

from tests.conftest import scene_path
from tools.accuracy import problems
from tools.accuracy import report as accuracy_report
from tools.accuracy import sweep as accuracy_sweep
from tools.accuracy.scene import QuantityError, scene_problem
from tools import cli

OSC_SCENE = """format: fpm-scene/1
name: Oscillator
simulation: {dt: auto, integrator: verlet, duration: 0.5}
particles:
  - {id: A, pos: [0, 0], support: [x, y]}
  - {id: B, pos: [1, 0], mass: 1.0, vel: [0.05, 0], support: [y]}
rods:
  - {id: AB, nodes: [A, B], EA: 1.0e4}
"""
TARGET = 0.05


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    path = tmp_path_factory.mktemp("acc") / "osc.yaml"
    path.write_text(OSC_SCENE)
    osc = problems.oscillator()
    osc.fracs = (0.1, 0.003, 0.001, 0.0003)
    sq = problems.square()
    sq.fracs = (0.9, 0.1)
    scene = scene_problem(str(path), "node:B.displacement", TARGET)
    probs = [osc, sq, scene]
    engines = accuracy_sweep.Engines(probs, effects=problems.EFFECTS)
    rows, refs = accuracy_sweep.sweep(probs, ("verlet", "euler"), ("f64",), engines=engines,
                                      reference_runs=True)
    scene.reference = refs[scene.key]
    accuracy_sweep.fill_errors(rows, probs)
    return {"rows": rows, "problems": probs, "engines": engines, "scene": scene, "path": str(path)}


def test_orders_appear_in_the_table(study, tmp_path):
    """The observed orders on the oscillator, as written in accuracy.md: verlet 2, euler 1."""
    accuracy_report.write_outputs(study["rows"], study["problems"][:2], str(tmp_path), 1e-3, 1.0, 1)
    md = (tmp_path / "accuracy.md").read_text()
    line = next(l for l in md.splitlines() if l.startswith("| oscillator |") and l.count("|") == 5)
    taylor2, verlet, euler = line.split("|")[2:5]
    assert float(verlet) == pytest.approx(2.0, abs=0.1)
    assert float(euler) == pytest.approx(1.0, abs=0.1)
    assert taylor2.strip() == "–"              # not run here
    for f in ("accuracy.csv", "accuracy.png"):
        assert (tmp_path / f).stat().st_size > 1000


def test_wall_times_monotone_and_honest(study):
    """Per problem and integrator the wall time grows as dt shrinks and is steps × the time per
    step; and that time per step (`step_time`, taken again here, next to the direct timing: on a
    2-core host a run of the suite's other worker made the study's own blocks 3× slower than a
    direct timing taken later, with an empty kernel cache) is what the steps of the longest run
    take when timed directly (sim.advance, the same engine, min of 2; the run loop's own checks
    between chunks are not counted)."""
    from types import SimpleNamespace
    by_key = {p.key: p for p in study["problems"]}
    for key in ("oscillator", "square"):
        for integ in ("verlet", "euler"):
            s = sorted((r for r in study["rows"] if r["problem"] == key and r["integrator"] == integ),
                       key=lambda r: -r["dt"])
            walls = [r["wall_s"] for r in s]
            assert all(b > a for a, b in zip(walls, walls[1:])), (key, integ, walls)
            longest, p = s[-1], by_key[key]
            for r in s:
                assert r["wall_s"] == r["steps"] * r["step_s"]
            sim = study["engines"].get(integ, "f64", p)
            run = SimpleNamespace(status=longest["status"], steps=longest["steps"])
            per_step = accuracy_sweep.step_time(sim, p, [(longest["dt"], run, longest["run_wall_s"])])
            sim.set_equilibrium_threshold(-1.0)
            direct = []
            for _ in range(2):
                accuracy_sweep.start(sim, p, longest["dt"])
                sim.advance(1)
                t0 = time.perf_counter()
                sim.advance(longest["steps"])
                direct.append(time.perf_counter() - t0)
            sim.set_equilibrium_threshold(accuracy_sweep.threshold(p, "f64"))
            wall = longest["steps"] * per_step
            assert 0.5 * wall < min(direct) < 5 * wall, (key, integ, direct, wall, longest)


def test_recommendation_meets_its_claim(study):
    """Rerun the recommended setting the way `fpm run --dt --integrator --precision` does and
    compare with the reference (a run at 10× finer dt) and with the closed form."""
    from engine.model.model import build_model
    from engine.run.runner import make_simulation, run, settings_for
    from engine.model.scene import load_scene
    scene_p = study["scene"]
    assert "not exact" in scene_p.reference_kind
    best = accuracy_sweep.recommend(study["rows"], TARGET, scene_p.key)
    assert best is not None and best["error"] <= TARGET
    line = accuracy_sweep.recommendation_line(best, TARGET)
    assert line.startswith(f"{best['integrator']} {best['precision']} at dt = ")
    scene = load_scene(study["path"])
    model = build_model(scene)
    st = settings_for(scene, model, dt=best["dt"], integrator=best["integrator"], precision=best["precision"])
    out = run(make_simulation(model, st), st)
    u = out.state.x[1] - model.x0[1]
    err = problems.rel_error(u, scene_p.reference)
    assert err <= TARGET
    assert err == pytest.approx(best["error"], rel=1e-3, abs=1e-12)
    w = 100.0                                    # closed form: u = v0/ω sin ωt
    exact = np.array([0.05 / w * math.sin(w * out.time), 0.0])
    assert problems.rel_error(u, exact) <= 1.1 * TARGET


def test_linear_solution_is_the_reference_in_the_linear_range():
    p = scene_problem(scene_path("two_bar.yaml"), "rod:AC.force")
    assert p.reference_kind.startswith("linear")
    assert p.reference[0] == pytest.approx(-1e4 / (2 * math.sin(math.pi / 4)), rel=1e-9)
    # the square at 260 kN yields: no linear reference, a fine run instead
    q = scene_problem(scene_path("hyperstatic_square.yaml"), "rod:CD.force")
    assert q.reference is None and "yield" in q.reference_kind


def _balance(e, e0):
    """(kinetic + strain − work of loads + dissipated − initial energy) / initial energy."""
    return (e["kinetic"] + e["strain"] + e["gravity_potential"] - e["work_loads"]
            + e["dissipated_damping"] + e["dissipated_plastic"] - e0) / e0


def _balance_history(sim, problem, dt, periods, samples_per_period):
    accuracy_sweep.start(sim, problem, dt)
    e = sim.measure()
    e0 = e["kinetic"] + e["strain"]
    steps_per_period = round(2 * math.pi / 100.0 / dt)
    assert steps_per_period % samples_per_period == 0
    out = []
    for _ in range(periods * samples_per_period):
        sim.advance(steps_per_period // samples_per_period)
        out.append(_balance(sim.measure(), e0))
    return np.array(out), steps_per_period


def test_energy_balance_verlet_bounded_taylor2_grows(study):
    """Undamped oscillator, ω dt = 0.05: verlet's energy balance error stays within its
    (ω dt)²/4 wobble over 80 periods (no drift: the last 20 periods are no worse than the
    first 20); taylor2's grows as (1 + (ω dt)²/2)ⁿ − 1 (tests/test_stability.py checks the
    rate from the state; this checks the engine's own ledgers)."""
    osc = study["problems"][0]
    wdt = 2 * math.pi / 125                 # 125 steps a period (ω dt ≈ 0.0503)
    dt = wdt / 100.0
    sim = study["engines"].get("verlet", "f64", osc)
    bal, _ = _balance_history(sim, osc, dt, 80, 25)       # every 5 steps
    first, last = np.abs(bal[:20 * 25]).max(), np.abs(bal[-20 * 25:]).max()
    assert 0.9 * wdt ** 2 / 4 <= first <= wdt ** 2 / 4 * 1.05
    assert last <= first * 1.03
    sim = study["engines"].get("taylor2", "f64", osc)
    bal, n = _balance_history(sim, osc, dt, 4, 1)
    expected = (1 + wdt ** 2 / 2) ** (n * np.arange(1, 5)) - 1
    assert bal == pytest.approx(expected, rel=0.02)


def test_bad_quantity_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "acc"
    code = cli.main(["accuracy", scene_path("two_bar.yaml"), "--quantity", "rod:XY.force", "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "XY" in err[0] and "AC" in err[0]
    assert not out.exists()
    code = cli.main(["accuracy", scene_path("two_bar.yaml"), "--quantity", "node:C.speed", "-o", str(out)])
    assert code == 2 and "displacement" in capsys.readouterr().err
    with pytest.raises(QuantityError):
        scene_problem(scene_path("two_bar.yaml"), "beam:AC.force")
    code = cli.main(["accuracy", scene_path("hard/near_mechanism.yaml"), "-o", str(out)])
    assert code == 2 and "static" in capsys.readouterr().err
    (tmp_path / "file.txt").write_text("x")
    code = cli.main(["accuracy", "-o", str(tmp_path / "file.txt" / "acc")])
    assert code == 2 and "not a folder" in capsys.readouterr().err
    code = cli.main(["accuracy", "--quantity", "rod:CD.force", "-o", str(out)])
    assert code == 2 and "SCENE" in capsys.readouterr().err
    code = cli.main(["accuracy", "--target", "0", "-o", str(out)])
    assert code == 2 and "--target" in capsys.readouterr().err
    assert not out.exists()


def test_step_timing_never_runs_past_a_safe_run(study):
    """taylor2 on the undamped oscillator blows up near the limit: the timing blocks replay at
    most the steps of a run that stayed finite (a blow-up inside a block, unchecked, crashed a
    worker on a contact scene), and when every run diverged fall back to the run's own time."""
    osc = study["problems"][0]
    sim = study["engines"].get("taylor2", "f64", osc)
    rows = accuracy_sweep.sweep([osc], ("taylor2",), ("f64",), fracs=(0.9, 0.3), engines=study["engines"])
    assert [r["status"] for r in rows] == ["diverged", "diverged"]
    assert all(math.isfinite(r["step_s"]) and r["step_s"] > 0 for r in rows)
    longest = max(rows, key=lambda r: (r["steps"], r["run_wall_s"]))
    assert rows[0]["step_s"] == pytest.approx(longest["run_wall_s"] / longest["steps"])
    calls = []
    advance = sim.advance
    sim.advance = lambda n: calls.append(n) or advance(n)
    try:
        runs = [(dt, *accuracy_sweep.timed(sim, osc, dt)) for _, dt in osc.dts((0.01, 0.003))]
        safe = max(out.steps for _, out, _ in runs if out.status != "diverged")
        calls.clear()
        assert accuracy_sweep.step_time(sim, osc, runs) > 0
    finally:
        del sim.advance
    assert calls and max(calls) < safe


def test_study_driver_fills_errors_from_the_fine_reference(study):
    """`fpm accuracy SCENE`'s driver (one process, verlet f64 only): the verlet f64 job runs the
    fine-dt reference, the errors are filled in after it, rows come out in ladder order."""
    from tools import accuracy
    spec = ("scene", study["path"], "node:B.displacement", TARGET, (0.3, 0.1))
    rows, probs, took, built = accuracy.study(spec, workers=1, configs=(("verlet", "f64"),))
    assert built == 1                          # one engine for the whole dt ladder and the reference
    assert [r["dt_fraction"] for r in rows] == [0.3, 0.1]
    assert probs[0].reference is not None and all(math.isfinite(r["error"]) for r in rows)
    assert rows[0]["error"] > rows[1]["error"]
    lines = accuracy_report.recommendations(rows, probs, 1.0)
    assert lines[0].startswith("osc: verlet f64 at dt = ")


def test_recommendation_ties_within_timing_noise_go_to_the_more_accurate():
    row = lambda wall, err, name: {"problem": "p", "wall_s": wall, "error": err, "integrator": name}
    rows = [row(1.00, 5e-4, "a"), row(1.00 * (1 + accuracy_sweep.TIE) * 0.99, 1e-4, "b"),
            row(2.0, 1e-6, "c"), row(0.5, 2e-3, "d"), row(0.9, math.nan, "e")]
    assert accuracy_sweep.recommend(rows, 1e-3, "p")["integrator"] == "b"
    assert accuracy_sweep.recommend(rows, 1e-5, "p")["integrator"] == "c"
    assert accuracy_sweep.recommend(rows, 1e-7, "p") is None
