"""Run control: results that do not depend on how the steps are chunked into launches (docs/numerics.mdreproducible), a scale-free divergence check, and a one-step run."""
import json
import math

import pytest

from engine.model.model import build_model
from engine.run.result import build_result, dumps
from engine.run.runner import check_every, make_simulation, run, settings_for
from engine.model.scene import parse_scene
from tests.conftest import load
from tools import cli

README_TWO_BAR = """format: fpm-scene/1
name: Two-bar truss
simulation: {dt: auto, integrator: verlet, duration: 5.0, stop: equilibrium, tolerance: 1.0e-7}
materials:
  steel: {EA: 2.0e8, damping: 5.0e3, mass_per_length: 7.85}
particles:
  - {id: A, pos: [0.0, 0.0], support: [x, y]}
  - {id: B, pos: [2.0, 0.0], support: [x, y]}
  - {id: C, pos: [1.0, 1.0]}
rods:
  - {id: AC, nodes: [A, C], material: steel}
  - {id: BC, nodes: [B, C], material: steel, yield_tension: 2.0e4, yield_compression: 1.5e4}
loads:
  - {node: C, force: [0.0, -1.0e4], ramp: 1.0}
history: {every: 100, probes: [{node: C, quantity: displacement}, {rod: AC, quantity: force}]}
"""


def result_text(sim, model, st, scene, **kw):
    """One run from the initial state on a (reused: no recompilation) simulation; the result
    JSON without wall_seconds."""
    sim.set_state(model.state())
    sim.reset_ledgers()
    out = run(sim, st, probes=scene.probes, history_every=scene.history_every, **kw)
    res = build_result(model, st, out, scene.name)
    res.pop("wall_seconds")
    return dumps(res) + json.dumps(out.history)


@pytest.mark.parametrize("name,layout,duration", [
    ("hyperstatic_square.yaml", "fused", None),     # default options: was 11 or 12 launches → 2 results
    ("hyperstatic_square.yaml", "gather", 0.3),
    ("newtons_cradle.yaml", "fused", None)])
def test_results_do_not_depend_on_chunking(name, layout, duration):
    """Three runs: no progress; progress shown (called after every launch); a slow host
    simulated by at most 7 steps per launch. Byte-identical results and history."""
    scene = load(name)
    model = build_model(scene)
    st = settings_for(scene, model, layout=layout, duration=duration)
    sim = make_simulation(model, st)
    shown, calls = [], []
    advance = sim.advance
    sim.advance = lambda n: calls.append(n) or advance(n)      # count the chunks
    a = result_text(sim, model, st, scene)
    chunks = len(calls)
    b = result_text(sim, model, st, scene, progress=lambda f, t: shown.append(f))
    calls.clear()
    c = result_text(sim, model, st, scene, max_chunk=7)
    assert len(calls) > 2 * chunks and max(calls) <= 7
    assert a == b == c
    assert shown and shown[-1] == 1.0


def test_check_schedule_is_fixed_by_the_scene():
    small, large = build_model(load("two_bar.yaml")), build_model(load("pratt_bridge.yaml"))
    assert check_every(small) == check_every(small) >= check_every(large) >= 100


def test_one_step_ramped_run_completes(tmp_path, capsys):
    """docs/numerics.md: a one-step run with a ramped load is not a divergence (the energy supplied is ~0
    after one step; the floor is set by the scene's load × size, never an absolute 1e-12 J)."""
    path = tmp_path / "two_bar.yaml"
    path.write_text(README_TWO_BAR)
    out = tmp_path / "r.json"
    assert cli.main(["run", str(path), "--duration", "1e-9", "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["status"] == "completed" and res["steps"] == 1
    assert "diverged" not in capsys.readouterr().err


def stiff_pair(EA, mass, periods=20.5):
    """A rod–mass pair under a step load, dt auto, for `periods` periods of ω = √(EA/m)."""
    omega = math.sqrt(EA / mass)
    doc = {"format": "fpm-scene/1",
           "simulation": {"dt": "auto", "integrator": "verlet", "duration": periods * 2 * math.pi / omega},
           "particles": [{"id": "A", "pos": [0, 0], "support": ["x", "y"]},
                         {"id": "B", "pos": [1, 0], "mass": mass, "support": ["y"]}],
           "rods": [{"id": "AB", "nodes": ["A", "B"], "EA": EA}],
           "loads": [{"node": "B", "force": [1.0e3, 0.0]}]}
    scene = parse_scene(doc, "stiff.yaml")
    model = build_model(scene)
    st = settings_for(scene, model)
    return model, st, run(make_simulation(model, st), st)


def test_stiff_tiny_mass_is_not_a_false_divergence():
    """EA 1e15 N on a 1e-6 kg particle (energies ~1e-12 J) completes like EA 1e9 at the same ω·dt,
    with the same displacement relative to F/k (undamped, at a half period: 2·F/k; for EA 1e15
    that is 2e-12 m on a position of 1 m, i.e. to within 1e-3 of its ulp-resolution)."""
    rel = []
    for EA in (1.0e9, 1.0e15):
        model, st, out = stiff_pair(EA, 1e-6)
        assert out.status == "completed", out.message
        u = out.state.x[1, 0] - 1.0
        rel.append(u / (1e3 / EA))
        assert rel[-1] == pytest.approx(2.0, rel=1e-2)
    assert rel[0] == pytest.approx(rel[1], rel=1e-3)
