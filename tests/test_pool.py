"""engine/core/pool.py: a kept, re-filled simulation gives the result file of a fresh one, byte for byte
(at a larger capacity, after a bigger model, after a model with moving loads, after another
collision scene), and is never handed out while someone holds it or after someone changed its
switches."""
import json
import weakref

import numpy as np
import pytest

from engine.core import pool
from engine.model.model import build_model
from engine.run.result import build_result, dumps
from engine.run.runner import make_simulation, run, settings_for
from tests.conftest import load

# (scene, duration or None) in the pooled order: each second one runs on the simulation the first
# left behind, and is compared with a fresh one (the first ones only leave their data there)
SCENES = [("pratt_bridge.yaml", 0.01), ("two_bar.yaml", 0.05),           # bigger model first
          ("pratt_crossing.yaml", 0.02), ("pratt_no_diagonal.yaml", 0.02),  # after moving loads
          ("collision_i.yaml", None), ("collision_ii.yaml", None)]     # collisions: exact sizes
COMPARED = [1, 3, 5]


def result_bytes(name, duration):
    """The result file and history CSV rows `fpm run --history` writes (wall time set to 0)."""
    scene = load(name)
    model = build_model(scene)
    st = settings_for(scene, model, duration=duration)
    sim = make_simulation(model, st)
    out = run(sim, st, probes=scene.probes, history_every=scene.history_every)
    out.wall_seconds = 0.0
    rows = [[repr(float(v)) for v in row] for row in out.history]
    return dumps(build_result(model, st, out, scene.name)), json.dumps(rows), sim.layout


@pytest.mark.heavy     # six builds (three fresh at exact sizes, three pooled): the suite's slowest test
def test_pooled_results_are_byte_identical_to_fresh():
    with pool.disabled():
        fresh = {k: result_bytes(*SCENES[k]) for k in COMPARED}
    pool.clear()
    reused = pool.stats["reused"]
    pooled = {k: result_bytes(*s) for k, s in enumerate(SCENES)}
    assert pool.stats["reused"] - reused == 3        # each second one ran on a kept one
    for k in COMPARED:
        assert pooled[k] == fresh[k], SCENES[k][0]
    assert json.loads(fresh[1][0])["status"] == "completed" and fresh[1][2] == "fused"
    caps = pool.capacities()
    assert {"particles": 16, "rods": 16}.items() <= caps[0].items()     # rounded up: padded
    assert any(c["particles"] == 2 and c["rods"] == 0 for c in caps)   # collisions: exact


def test_a_held_or_changed_simulation_is_not_handed_out():
    scene = load("two_bar.yaml")
    model = build_model(scene)
    st = settings_for(scene, model)
    a = make_simulation(model, st)
    b = make_simulation(model, st)
    assert b is not a                  # a is still held here
    a_id = id(a)
    del a
    c = make_simulation(model, st)
    assert id(c) == a_id               # released: re-filled, not rebuilt
    assert np.array_equal(c.get_state().x, model.x0) and c.t == 0.0
    b.d.cs.revisit_all = True          # a compile-time switch changed by its user
    gone = weakref.ref(b)
    del b
    d = make_simulation(model, st)
    assert gone() is None or (d is not gone() and not pool.holds(gone()))
