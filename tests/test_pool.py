"""engine/pool.py: a kept, re-filled simulation gives the result file of a fresh one, byte for byte
(in another order, at a larger capacity, after a bigger model and after a collision scene), and
is never handed out while someone holds it or after someone changed its switches."""
import json
import weakref

import numpy as np

from engine import pool
from engine.model import build_model
from engine.result import build_result, dumps
from engine.runner import make_simulation, run, settings_for
from tests.conftest import load

# (scene, duration or None): pairs that share one kept simulation in the pooled order below
SCENES = [("two_bar.yaml", 0.05), ("pratt_bridge.yaml", 0.05),        # one key: bigger model first
          ("pratt_no_diagonal.yaml", 0.02), ("pratt_crossing.yaml", 0.05),  # moving loads, probes
          ("collision_i.yaml", None), ("collision_ii.yaml", None)]     # collisions: exact sizes
POOLED_ORDER = [1, 0, 3, 2, 5, 4]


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


def test_pooled_results_are_byte_identical_to_fresh():
    with pool.disabled():
        fresh = [result_bytes(*s) for s in SCENES]
    pool.clear()
    reused = pool.stats["reused"]
    pooled = {k: result_bytes(*SCENES[k]) for k in POOLED_ORDER}
    assert pool.stats["reused"] - reused == 3        # the second of each pair ran on a kept one
    for k, (name, _) in enumerate(SCENES):
        assert pooled[k] == fresh[k], name
    assert json.loads(fresh[3][0])["status"] == "completed" and len(json.loads(fresh[3][1])) > 2
    caps = [e[1] for e in pool._kept]
    assert {"particles": 16, "rods": 16}.items() <= caps[0].items()     # rounded up: padded
    assert any(c["particles"] == 2 and c["rods"] == 0 for c in caps)   # collisions: exact


def test_a_held_or_changed_simulation_is_not_handed_out():
    pool.clear()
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
    b.merge_drift = not b.merge_drift  # a compile-time switch changed by its user
    gone = weakref.ref(b)
    del b
    d = make_simulation(model, st)
    assert gone() is None or (d is not gone() and all(e[2] is not gone() for e in pool._kept))
