"""Behaviour through the public API, each an exact statement: a free particle falls as the
closed form says, to round-off, in every layout; no damping effect, no damping dissipation (exactly
0, however large the rods' damping coefficients); the same scene gives the same bits twice."""
import numpy as np
import pytest

from engine.core.pool import acquire      # a kept, compiled Simulation re-filled (engine/core/pool.py)
from engine.model.model import build_model
from engine.model.scene import parse_scene

EPS = np.finfo(float).eps


def scene(**kw):
    doc = {"format": "fpm-scene/1", "name": "t"}
    doc.update(kw)
    return build_model(parse_scene(doc, "t.yaml"))


@pytest.mark.parametrize("integrator,layout,dim", [("verlet", "fused", 2), ("taylor2", "gather", 2),
                                                   ("taylor2", "fused", 3), ("verlet", "gather", 3)])
def test_a_free_particle_falls_as_x0_plus_v0_t_plus_g_t2_over_2(integrator, layout, dim):
    """Under a constant acceleration both integrators are exact (x += v dt + g dt²/2,
    v += g dt: the Taylor series ends at dt²), so after n steps only round-off remains: at most
    a few ulp of the largest coordinate per step, bound here by 4 n eps max|x|. A second particle
    with gravity off (the same scene, effects without gravity) moves in a straight line."""
    g = [0.0, -9.81] if dim == 2 else [0.0, 0.0, -9.81]
    x0, v0 = ([0.5, 10.0], [1.0, 2.0]) if dim == 2 else ([0.5, -0.25, 10.0], [1.0, -0.5, 2.0])
    model = scene(gravity=g, particles=[{"id": "P", "pos": x0, "vel": v0, "mass": 2.0}], **({"dimension": 3} if dim == 3 else {}))
    dt, n = 1e-3, 800
    fall = acquire(model, effects=frozenset({"gravity"}), integrator=integrator, dt=dt, layout=layout)
    drift = acquire(model, effects=frozenset(), integrator=integrator, dt=dt, layout=layout)
    assert fall.plan.layout == layout and fall.plan.dim == dim
    fall.advance(n)
    drift.advance(n)
    t = n * dt
    x0, v0, g = map(np.array, (x0, v0, g))
    want = x0 + v0 * t + 0.5 * g * t * t
    got = fall.get_state()
    bound = 4 * n * EPS * np.abs(want).max()
    assert np.abs(got.x[0] - want).max() <= bound
    assert np.abs(got.v[0] - (v0 + g * t)).max() <= 4 * n * EPS * np.abs(v0 + g * t).max()
    assert got.x[0][-1] < x0[-1] + v0[-1] * t - 3.0                         # it fell g t²/2 = 3.1 m
    assert np.abs(drift.get_state().x[0] - (x0 + v0 * t)).max() <= bound
    assert np.array_equal(drift.get_state().v[0], v0)                      # no force: v unchanged, bit for bit


def oscillating_truss():
    """A triangle swinging on a pin under gravity, with large damping coefficients on its rods."""
    parts = [{"id": "A", "pos": [0.0, 0.0], "support": ["x", "y"]}, {"id": "B", "pos": [1.0, 0.0], "vel": [0.0, 2.0]},
             {"id": "C", "pos": [0.5, 0.8], "vel": [-1.0, 0.0]}]
    rods = [{"id": r, "nodes": list(r), "EA": 1e5, "damping": 400.0, "mass_per_length": 1.0}
            for r in ("AB", "BC", "CA")]
    return scene(particles=parts, rods=rods, gravity=[0.0, -9.81])


@pytest.mark.parametrize("layout", ["fused", "gather"])
def test_no_damping_effect_no_damping_dissipation(layout):
    """With the damping effect off, dissipated_damping is exactly 0.0 however the rods move and
    whatever their damping coefficients; with it on, the same run dissipates."""
    model = oscillating_truss()
    on = {"gravity", "rods", "damping"}
    e = {}
    for name, effects in (("off", on - {"damping"}), ("on", on)):
        sim = acquire(model, effects=frozenset(effects), dt=2e-5, layout=layout)
        sim.advance(2000)
        e[name] = sim.measure()
        assert e[name]["kinetic"] > 0.1                   # it moves
    assert e["off"]["dissipated_damping"] == 0.0
    assert e["on"]["dissipated_damping"] > 1e-3


@pytest.mark.parametrize("layout", ["fused", "gather"])
def test_the_same_scene_gives_the_same_bits(layout):
    """One scene run twice as a fresh simulation starts (the second time in two calls of
    advance) ends in the same state bit for bit: positions, velocities, plastic strains and
    every energy and ledger."""
    model = oscillating_truss()
    eff = frozenset({"gravity", "rods", "damping"})
    a = acquire(model, effects=eff, dt=2e-5, layout=layout)
    a.advance(1000)
    sa, ea = a.get_state(), a.measure()
    del a
    b = acquire(model, effects=eff, dt=2e-5, layout=layout)     # may be the same one, re-filled
    b.advance(400)
    b.advance(600)
    sb = b.get_state()
    for k in ("x", "v", "eps_p"):
        assert getattr(sa, k).tobytes() == getattr(sb, k).tobytes(), k
    assert b.measure() == ea
