"""The Taichi kernels agree with the independent NumPy step, step by step (f64, round-off),
on a random truss with yielding, damping, ramped loads and gravity, for every integrator and
kernel layout; and the gather layout is bit-reproducible."""
import hashlib

import numpy as np
import pytest

from engine.core import reference
from engine.model.model import build_model
from engine.core.pool import acquire      # a kept, compiled Simulation re-filled (engine/core/pool.py)
from tests.test_effects import random_truss


@pytest.mark.parametrize("integrator,layout", [("verlet", "fused"), ("taylor2", "fused"),
                                               ("euler", "fused"), ("verlet", "atomic"),
                                               ("verlet", "gather")])
def test_taichi_equals_numpy_reference(integrator, layout):
    m = build_model(random_truss())
    eff = frozenset({"gravity", "loads", "rods", "plasticity", "damping"})
    dt = 2e-4
    sim = acquire(m, effects=eff, integrator=integrator, dt=dt, layout=layout)
    st = m.state()
    a, st = reference.initial_accel(m, st, eff)
    yielded_any = False
    for block in range(6):
        sim.advance(50)
        for _ in range(50):
            st, a, F, R = reference.step(m, st, a, dt, integrator, eff)
        got = sim.get_state()
        scale = np.abs(st.x).max()
        assert np.abs(got.x - st.x).max() <= 1e-11 * scale, f"block {block}"
        assert np.abs(got.v - st.v).max() <= 1e-8 * max(np.abs(st.v).max(), 1e-12)
        assert np.abs(got.eps_p - st.eps_p).max() <= 1e-11
        yielded_any |= bool(np.any(st.eps_p != 0))
    d = sim.derived()
    if integrator == "verlet":  # its last force evaluation is at the final state, as the reference's
        assert np.abs(d["rod_force"] - F).max() <= 1e-7 * np.abs(F).max()
        assert np.abs(d["reaction"] - R).max() <= 1e-7 * np.abs(R).max()
    assert yielded_any, "the test truss must yield somewhere"


def state_hash(sim):
    s = sim.get_state()
    return hashlib.sha256(s.x.tobytes() + s.v.tobytes() + s.eps_p.tobytes()).hexdigest()


def test_gather_is_bit_reproducible_and_matches_atomic():
    m = build_model(random_truss(seed=11, n=40))
    eff = frozenset({"gravity", "loads", "rods", "plasticity", "damping"})
    hashes, states = [], []
    for layout in ("gather", "gather", "atomic"):
        sim = acquire(m, effects=eff, dt=2e-4, layout=layout)
        sim.advance(300)
        hashes.append(state_hash(sim))
        states.append(sim.get_state())
    assert hashes[0] == hashes[1]
    assert np.abs(states[0].x - states[2].x).max() <= 1e-12 * np.abs(states[2].x).max()


def test_gather_drift_merge_is_bit_identical():
    """The gather layout's particle pass takes the next step's kick and drift inside one
    advance() call; the same 300 steps with the separate kick–drift pass give the same bits,
    and the run that tracks the residual (one-pass gather, f and f_d apart) agrees to
    round-off."""
    m = build_model(random_truss(seed=5, n=30))
    eff = frozenset({"gravity", "loads", "rods", "plasticity", "damping"})
    one = acquire(m, effects=eff, dt=2e-4, layout="gather")
    assert one.plan.merge_opening and one.passes[0] == "kick_drift" and "kick_drift" not in one.passes[1:]
    assert one.passes[-1].endswith("+kick_drift_next")
    one.advance(300)
    apart = acquire(m, effects=eff, dt=2e-4, layout="gather")     # `one` is held: another instance
    for _ in range(300):        # one step a call: each runs its own opening loop, none is merged
        apart.advance(1)
    assert state_hash(one) == state_hash(apart)
    tracked = acquire(m, effects=eff, dt=2e-4, layout="gather", stop_equilibrium=True)
    tracked.set_equilibrium_threshold(-1.0)       # never stops
    assert tracked.plan.rods_by == "both_ends"
    tracked.advance(300)
    a, b = one.get_state(), tracked.get_state()
    assert np.any(a.eps_p != 0)
    assert np.abs(a.x - b.x).max() <= 1e-12 * np.abs(a.x).max()
    assert np.abs(a.eps_p - b.eps_p).max() <= 1e-12


@pytest.mark.parametrize("integrator", ["taylor2", "euler"])
def test_gather_keeps_a_in_registers_within_a_block(integrator):
    """Taylor2 and euler in the two-pass gather store a only on the last step of an advance()
    (P.a_per_block): 300 steps in one call and 300 calls of one step (each storing a) give the
    same bits, the accelerations included."""
    m = build_model(random_truss(seed=5, n=30))
    eff = frozenset({"gravity", "loads", "rods", "plasticity", "damping"})
    one = acquire(m, effects=eff, integrator=integrator, dt=2e-4, layout="gather")
    assert one.plan.a_per_block and not one.plan.merge_opening
    one.advance(300)
    apart = acquire(m, effects=eff, integrator=integrator, dt=2e-4, layout="gather")
    for _ in range(300):
        apart.advance(1)
    assert state_hash(one) == state_hash(apart)
    a, b = one.d.st.a.to_numpy(), apart.d.st.a.to_numpy()
    assert np.any(a != 0) and np.array_equal(a, b)
