"""Collisions: the paper's Tables 1 and 2 through `fpm run`; broad phase == brute force;
1,000 discs keep their energy; Newton's cradle."""
import json
import math

import numpy as np
import pytest

from engine.core import pool, reference
from engine.model.model import build_model
from engine.model.scene import parse_scene
from engine.core.simulation import Simulation
from tests.conftest import load, scene_path, simulate
from tools import cli

# Expected velocities from eqs. 8–9 (derived here, compared with the paper's printed values)
def eqs_8_9(m1, m2, v1, v2, cr):
    return ((cr * m2 * (v2 - v1) + m1 * v1 + m2 * v2) / (m1 + m2),
            (cr * m1 * (v1 - v2) + m1 * v1 + m2 * v2) / (m1 + m2))


TABLE1 = {  # case: (Cr, m1, m2, paper's v1 [cm/s], paper's v2 [cm/s])
    "i": (0.0, 1, 1, 250.00, 250.00), "ii": (0.5, 1, 1, 125.00, 375.00),
    "iii": (1.0, 1, 1, 0.00, 500.00), "iv": (1.0, 1, 10000, -499.90, 0.10),
    "v": (1.0, 10000, 1, 499.90, 999.90)}


def run_cli(tmp_path, name):
    out = tmp_path / f"{name}.json"
    assert cli.main(["run", scene_path(name), "-o", str(out)]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("case", list(TABLE1))
def test_table1(tmp_path, case):
    cr, m1, m2, p1, p2 = TABLE1[case]
    res = run_cli(tmp_path, f"collision_{case}.yaml")
    v1, v2 = res["particles"]["P1"]["vel"], res["particles"]["P2"]["vel"]
    e1, e2 = eqs_8_9(m1, m2, 5.0, 0.0, cr)
    assert v1[0] == pytest.approx(e1, abs=1e-9) and v2[0] == pytest.approx(e2, abs=1e-9)
    assert round(v1[0] * 100, 2) == p1 and round(v2[0] * 100, 2) == p2  # to the printed 0.01 cm/s
    assert v1[1] == 0 and v2[1] == 0


def test_table2_oblique(tmp_path):
    """Case vi: line of centres at θ = 0.524105 rad at contact (see the scene); equal masses,
    elastic: P2 takes the normal component 5 cos θ (cos θ, sin θ), P1 keeps the tangential one."""
    th = 0.524105
    res = run_cli(tmp_path, "collision_vi.yaml")
    v = np.array([res["particles"]["P1"]["vel"], res["particles"]["P2"]["vel"]])
    n = np.array([math.cos(th), math.sin(th)])
    exp2 = 5 * math.cos(th) * n
    exp1 = np.array([5.0, 0]) - exp2
    assert v[0] == pytest.approx(exp1, abs=1e-9) and v[1] == pytest.approx(exp2, abs=1e-9)
    printed = [125.22, -216.63, 374.78, 216.63]
    assert [round(c * 100, 2) for c in (*v[0], *v[1])] == printed


@pytest.mark.parametrize("dt", [1e-3, 7e-3])
def test_contact_normal_independent_of_overlap_depth(dt):
    """The same oblique impact with a small and a large step (deep overlap at the end of the
    step) gives the same velocities: the normal is taken at the instant of contact."""
    m, st, out = simulate("collision_vi.yaml", dt=dt)
    assert out.state.v[1] == pytest.approx([3.7478, 2.1663], abs=1e-4)


def disc_scene(n, seed, box=4.0, r=0.12):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-box, box, (n, 2))
    pos[1:40:2] = pos[0:40:2] + 0.2 * r      # the rod-joined pairs below overlap
    rad = rng.uniform(0.3 * r, r, n)
    parts = [{"id": f"d{i}", "pos": pos[i].tolist(), "mass": 1.0, "radius": float(rad[i])} for i in range(n)]
    # joined pairs never collide; half the rods name their higher-numbered end first
    rods = [{"id": f"r{k}", "nodes": [f"d{k}", f"d{k + 1}"][::1 if k % 4 else -1], "EA": 1e3}
            for k in range(0, 40, 2)]
    return parse_scene({"format": "fpm-scene/1", "particles": parts, "rods": rods}, "discs.yaml")


@pytest.mark.parametrize("seed", [1, 2])
def test_broad_phase_equals_all_pairs(seed):
    m = build_model(disc_scene(600, seed))
    sim = pool.acquire(m, effects=frozenset({"collisions"}), dt=1e-3)   # both seeds: one compile
    got = [tuple(p) for p in sim.contact_pairs()]
    expect = reference.all_pairs(m, m.x0, margin=sim.d.cs.margin)
    assert len(expect) > 50          # a real test: many overlapping pairs
    assert got == expect


def test_thousand_discs_keep_energy():
    m, st, out = simulate("disc_box.yaml")
    assert out.status == "completed" and out.time >= 10.0
    k0 = 0.5 * (m.mass[:, None] * m.v0 ** 2).sum()
    assert out.energy["kinetic"] == pytest.approx(k0, rel=1e-2)
    x = out.state.x
    d = np.hypot(*(x[:, None, :] - x[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    overlap = (m.radius[:, None] + m.radius[None, :] - d).max()
    assert overlap < 0.01 * m.radius.min()
    assert np.all(np.abs(x) <= 5.0 - m.radius[:, None] + 1e-12)


def test_newtons_cradle_passes_momentum():
    """Released from 30° on 1 m rods, ball 1 arrives at √(2 g L (1 − cos 30°)); after the
    impact the last ball leaves with (nearly) that speed and the first stops."""
    m, st, out = simulate("newtons_cradle.yaml", duration=0.52)  # impact at t ≈ 0.51 s
    v_in = math.sqrt(2 * 9.81 * 1.0 * (1 - math.cos(math.radians(30))))
    v = out.state.v[5:]      # balls B1..B5
    speed = np.hypot(v[:, 0], v[:, 1])
    assert speed[4] == pytest.approx(v_in, rel=0.005)
    assert speed[:4].max() < 0.002 * v_in


def test_gauss_seidel_skips_only_what_cannot_change():
    """Later sweeps revisit only pairs with a particle moved since the previous sweep: a
    thousand discs give the same bits as revisiting every pair in every sweep."""
    import hashlib
    m = build_model(load("disc_box.yaml"))
    sims = []
    for revisit in (False, True):
        # the default (skipping) one may be a kept one; the switch is compiled in: a fresh one
        sim = Simulation(m, effects=None, dt=2e-3) if revisit else pool.acquire(m, dt=2e-3)
        sim.d.cs.revisit_all = revisit        # read when the step compiles (first advance)
        sim.advance(400)
        sims.append(sim)
    h = [hashlib.sha256(s.d.st.x.to_numpy().tobytes() + s.d.st.v.to_numpy().tobytes()).hexdigest() for s in sims]
    assert h[0] == h[1]
    assert sims[0].d.cs.sweeps_done[None] > 400         # later sweeps did run


def test_parallel_broad_phase_order_is_reproducible():
    """The parallel layout fills cells with atomic slots (thread order), then sorts each cell by
    particle index, and writes pairs at prefix-sum offsets: the raw pair order (which is the
    Gauss–Seidel order) is the same every time. Without the sort, 20 broad phases of this dense
    scene gave 12 different orders."""
    m = build_model(disc_scene(20000, 1, box=6.0, r=0.12))
    sim = Simulation(m, effects=frozenset({"collisions"}), dt=1e-3, layout="atomic")
    orders = set()
    for _ in range(20):
        pairs = sim.contact_pairs(sort=False)
        orders.add(pairs.tobytes())
    assert len(pairs) > 100_000 and len(orders) == 1
