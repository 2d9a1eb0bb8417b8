"""Kernel-level tests: each stage of the step run ALONE on a few fields built by hand (no
Simulation, no scene), against its closed form. The stage functions are the ones the step runs
(engine/core/stages.py composes them); `stages.run_alone` launches any list of them. Then the
stage declarations (engine/core/access.py) held to the code: every loop of the step run alone on a
small model reads and writes only what it declares, bit for bit; and every step list of every plan
reads a per-step quantity only after this step wrote it (`stages.order_problems`).
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest
import taichi as ti

from engine.core import stages
from engine.core.device import Device
from engine.core.kernels import contacts, forces
from engine.core.plan import choose_plan
from engine.core.stages import Loop, Opt

CAPS = {"particles": 3, "rods": 2, "loads": 1, "schedule": 1, "moving": 1, "path": 2}


def tiny(effects, integrator="verlet", layout="fused", dim=2, walls=None):
    """A plan and device for 3 particles and 2 rods (0–1, 1–2), fields filled by hand."""
    model = SimpleNamespace(n_particles=3, n_rods=2, dim=dim, walls=walls)
    P = choose_plan(model, frozenset(effects), integrator, "f64", layout, capacity=CAPS)
    d = Device(P, CAPS)
    d.ctl.n_particles[None], d.ctl.n_rods[None] = 3, 2
    d.pt.mass.from_numpy(np.ones(3))
    d.pt.inv_mass.from_numpy(np.ones(3))
    d.rods.i.from_numpy(np.array([0, 1], np.int32))
    d.rods.j.from_numpy(np.array([1, 2], np.int32))
    d.rods.begin.from_numpy(np.array([0, 1, 2, 2], np.int32))      # 0 begins rod 0, 1 begins rod 1
    d.rods.end_start.from_numpy(np.array([0, 0, 1, 2], np.int32))  # 1 ends rod 0, 2 ends rod 1
    d.rods.adj_end.from_numpy(np.array([0, 1], np.int32))
    return P, d


def set_rods(d, L0, EA, fy=(np.inf, np.inf), C=(0.0, 0.0)):
    L0, EA = np.asarray(L0, float), np.asarray(EA, float)
    d.rods.L0.from_numpy(L0)
    d.rods.inv_L0.from_numpy(1.0 / L0)
    d.rods.EA.from_numpy(EA)
    d.rods.eps_t.from_numpy(np.asarray(fy, float) / EA)
    d.rods.eps_c.from_numpy(np.asarray(fy, float) / EA)
    d.rods.C.from_numpy(np.asarray(C, float))
    if hasattr(d.rods, "mat"):                  # parallel layouts: rod r uses material row r here
        d.rods.mat.from_numpy(np.arange(len(L0), dtype=np.int32))


def run(P, d, *loops, t=0.0, dt=1e-3):
    stages.run_alone(P, d, tuple(loops), t, dt)


def rod_pass(P):
    return stages.loop(P, forces.scatter_loop, Opt(write=True))


def clear(P):
    return stages.loop(P, forces.clear_loop, Opt(write=True))


def test_rod_stage_alone_is_hookes_law():
    P, d = tiny({"rods"})
    set_rods(d, L0=[1.0, 2.0], EA=[100.0, 300.0])
    x = np.array([[0.0, 0.0], [1.1, 0.0], [1.1, 1.8]])       # ε = +0.1 (tension), −0.1 (compression)
    d.st.x.from_numpy(x)
    run(P, d, clear(P), rod_pass(P))
    f = d.out.f.to_numpy()
    F0, F1 = 100.0 * 0.1, 300.0 * -0.1                         # N = EA·ε
    np.testing.assert_allclose(f[0], [F0, 0.0], rtol=1e-12)   # tension pulls the first node along +e
    np.testing.assert_allclose(f[1], [-F0, F1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f[2], [0.0, -F1], atol=1e-12)
    assert abs(f.sum(axis=0)).max() < 1e-12                   # internal forces balance


def test_rod_store_stage_reads_each_rods_row_of_the_shared_material_table():
    """Parallel layouts: rods index a table of distinct (εt, εc, EA, C) rows (`rods.mat`).
    Rows swapped against the rods: each rod takes the other's stiffness."""
    P, d = tiny({"rods"}, layout="gather")
    assert P.shared_materials
    set_rods(d, L0=[1.0, 2.0], EA=[100.0, 300.0])
    d.rods.mat.from_numpy(np.array([1, 0], np.int32))        # rod 0 → row 1 (EA 300), rod 1 → row 0
    d.st.x.from_numpy(np.array([[0.0, 0.0], [1.1, 0.0], [1.1, 1.8]]))
    run(P, d, stages.loop(P, forces.rods_store_loop))
    fv = d.out.rod_fvec.to_numpy()
    np.testing.assert_allclose(fv[0], [300.0 * 0.1, 0.0], rtol=1e-12)       # its force on its first node
    np.testing.assert_allclose(fv[1], [0.0, 100.0 * -0.1], atol=1e-12)   # compression pushes node 1 along −e


def test_plasticity_alone_loading_and_unloading():
    P, d = tiny({"rods", "plasticity"})
    EA, fy, L0 = 1000.0, 20.0, 1.0                            # elastic range ε ≤ 0.02
    set_rods(d, L0=[L0, L0], EA=[EA, EA], fy=(fy, fy))
    x = np.array([[0.0, 0.0], [1.05, 0.0], [2.05, 0.0]])      # rod 0: ε = 0.05, rod 1: 0
    d.st.x.from_numpy(x)
    run(P, d, clear(P), rod_pass(P))
    ep = d.st.eps_p.to_numpy()
    assert ep[0] == pytest.approx(0.05 - fy / EA, rel=1e-12) and ep[1] == 0.0
    assert d.out.f.to_numpy()[0][0] == pytest.approx(fy, rel=1e-12)      # capped at the yield force
    assert d.led.diss_plastic.to_numpy().sum() == pytest.approx(fy * (0.05 - 0.02) * L0, rel=1e-12)
    # unloading to ε = 0.04: elastic, εp unchanged, F = EA(ε − εp)
    x[1, 0], x[2, 0] = 1.04, 2.04
    d.st.x.from_numpy(x)
    run(P, d, clear(P), rod_pass(P))
    assert d.st.eps_p.to_numpy()[0] == pytest.approx(0.03, rel=1e-12)
    assert d.out.f.to_numpy()[0][0] == pytest.approx(EA * (0.04 - 0.03), rel=1e-9)
    # reversed into compression past −Fy: εp follows from the other side
    x[1, 0], x[2, 0] = 0.98, 1.98
    d.st.x.from_numpy(x)
    run(P, d, clear(P), rod_pass(P))
    assert d.st.eps_p.to_numpy()[0] == pytest.approx(-0.02 + fy / EA, abs=1e-15)
    assert d.out.f.to_numpy()[0][0] == pytest.approx(-fy, rel=1e-9)


def test_damping_alone_opposes_the_axial_relative_velocity():
    P, d = tiny({"rods", "damping"})
    C, dt = 7.0, 1e-3
    set_rods(d, L0=[1.0, 1.0], EA=[100.0, 100.0], C=(C, C))
    d.st.x.from_numpy(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))   # unstretched: no elastic force
    d.st.v.from_numpy(np.array([[0.0, 0.0], [0.3, 0.5], [0.3, 0.5]]))   # rod 0 opens at 0.3 m/s
    run(P, d, clear(P), rod_pass(P), dt=dt)
    f = d.out.f.to_numpy()
    np.testing.assert_allclose(f[0], [C * 0.3, 0.0], rtol=1e-12)        # pulls node 0 after node 1
    np.testing.assert_allclose(f[1], [-C * 0.3, 0.0], rtol=1e-12)
    np.testing.assert_allclose(f[2], [0.0, 0.0], atol=1e-15)            # rod 1 moves rigidly
    assert d.led.diss_damping.to_numpy().sum() == pytest.approx(C * 0.3 ** 2 * dt, rel=1e-12)


def test_supports_alone_give_the_reaction_and_zero_acceleration():
    P, d = tiny({"loads"})
    d.pt.fixed.from_numpy(np.array([[1, 1], [0, 1], [0, 0]], np.int32))
    d.out.f.from_numpy(np.array([[2.0, -3.0], [5.0, 7.0], [1.0, 1.0]]))
    d.st.v.from_numpy(np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]))
    run(P, d, stages.loop(P, forces.supports_loop, Opt(write=True)))
    np.testing.assert_array_equal(d.out.reaction.to_numpy(), [[-2.0, 3.0], [0.0, -7.0], [0.0, 0.0]])
    np.testing.assert_array_equal(d.st.a.to_numpy(), [[0.0, 0.0], [5.0, 0.0], [1.0, 1.0]])
    np.testing.assert_array_equal(d.st.v.to_numpy(), [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])


@pytest.mark.parametrize("name", ["verlet", "taylor2", "euler"])
def test_integrator_halves_alone(name):
    """Under a constant acceleration a: Verlet's opening (kick + drift) then closing (kick);
    taylor2's eq. 1; symplectic Euler — each against its formula for one step."""
    P, d = tiny({"loads"}, integrator=name)
    x0, v0, a, dt = 1.0, 2.0, 3.0, 0.1
    d.st.x.from_numpy(np.full((3, 2), x0))
    d.st.v.from_numpy(np.full((3, 2), v0))
    d.st.a.from_numpy(np.full((3, 2), a))
    run(P, d, Loop(stages.opening_loop), Loop(stages.closing_loop), dt=dt)
    x, v = d.st.x.to_numpy()[0, 0], d.st.v.to_numpy()[0, 0]
    if name == "euler":
        ve = v0 + a * dt
        expect = (x0 + ve * dt, ve)
    else:       # Verlet with a_{n+1} = a_n and taylor2 agree: x + v dt + a dt²/2, v + a dt
        expect = (x0 + v0 * dt + 0.5 * a * dt * dt, v0 + a * dt)
    assert (x, v) == pytest.approx(expect, rel=1e-14)


def test_contact_pass_alone_eqs_7_to_9():
    """Two discs (r = 0.5) met head-on along x at 1 and −1 m/s, overlapping by 0.1 m at the end
    of the step: the pass separates them to touching (split by inverse mass, eq. 7) and sets the
    normal velocities by eqs. 8–9 with Cr = 0.8; the tangential components are unchanged."""
    P, d = tiny({"collisions"})
    d.ctl.n_particles[None], d.ctl.n_rods[None] = 2, 0
    m1, m2, e = 1.0, 3.0, 0.8
    d.rods.begin.from_numpy(np.zeros(4, np.int32))
    d.rods.end_start.from_numpy(np.zeros(4, np.int32))
    d.pt.radius.from_numpy(np.array([0.5, 0.5, 0.0]))
    d.cs.w.from_numpy(np.array([1 / m1, 1 / m2, 0.0]))
    d.cs.idx.from_numpy(np.array([0, 1, 0], np.int32))
    d.cs.n[None] = 2
    d.cs.h_min[None] = 2.5
    d.cs.bb.from_numpy(np.array([1e30, 1e30, -1e30, -1e30]))
    d.cs.restitution[None] = e
    d.cs.max_sweeps[None] = 4
    x = np.array([[0.0, 0.0], [0.9, 0.0], [5.0, 5.0]])
    d.st.x.from_numpy(x)
    d.st.x_prev.from_numpy(np.array([[-0.2, 0.0], [1.1, 0.0], [5.0, 5.0]]))
    d.st.v.from_numpy(np.array([[1.0, 0.25], [-1.0, 0.0], [0.0, 0.0]]))
    run(P, d, stages.loop(P, contacts.collisions_loop))
    xs, vs = d.st.x.to_numpy(), d.st.v.to_numpy()
    assert xs[1, 0] - xs[0, 0] == pytest.approx(1.0, rel=1e-12)            # touching
    w1, w2 = 1 / m1, 1 / m2
    assert xs[0, 0] == pytest.approx(-0.1 * w1 / (w1 + w2), rel=1e-12)     # eq. 7 split
    u1 = (m1 * 1 + m2 * -1 - m2 * e * (1 - -1)) / (m1 + m2)                # eqs. 8–9
    u2 = (m1 * 1 + m2 * -1 + m1 * e * (1 - -1)) / (m1 + m2)
    assert vs[0, 0] == pytest.approx(u1, rel=1e-12) and vs[1, 0] == pytest.approx(u2, rel=1e-12)
    assert vs[0, 1] == 0.25 and vs[1, 1] == 0.0                            # tangential unchanged
    assert m1 * vs[0, 0] + m2 * vs[1, 0] == pytest.approx(m1 - m2, rel=1e-12)   # momentum


def test_rod_stage_in_3d_is_the_same_law():
    """The same stage function with dim = 3: a rod along (1, 2, 2)/3 stretched 10%."""
    P, d = tiny({"rods"}, dim=3)
    set_rods(d, L0=[3.0, 1.0], EA=[50.0, 50.0])
    d.st.x.from_numpy(np.array([[0.0, 0.0, 0.0], [1.1, 2.2, 2.2], [1.1, 2.2, 3.2]]))
    run(P, d, clear(P), rod_pass(P))
    f = d.out.f.to_numpy()
    np.testing.assert_allclose(f[0], 50.0 * 0.1 * np.array([1, 2, 2]) / 3, rtol=1e-12)
    assert abs(f[2]).max() < 1e-12 and math.isclose(np.linalg.norm(f[1] + f[0]), 0.0, abs_tol=1e-12)


def contact_device(x, x_prev, v, radius, mass, dim, restitution=1.0, layout="fused"):
    """A plan and device with only the contact fields filled: n discs/spheres, no rods."""
    n = len(x)
    caps = {"particles": n, "rods": 1, "loads": 1, "schedule": 1, "moving": 1, "path": 2}
    model = SimpleNamespace(n_particles=n, n_rods=0, dim=dim, walls=None)
    P = choose_plan(model, frozenset({"collisions"}), "verlet", "f64", layout, capacity=caps)
    d = Device(P, caps)
    d.ctl.n_particles[None] = n
    d.rods.begin.from_numpy(np.zeros(n + 1, np.int32))
    d.rods.end_start.from_numpy(np.zeros(n + 1, np.int32))
    d.pt.radius.from_numpy(np.asarray(radius, float))
    d.cs.w.from_numpy(1.0 / np.asarray(mass, float))
    d.cs.idx.from_numpy(np.arange(n, dtype=np.int32))
    d.cs.n[None] = n
    d.cs.h_min[None] = 2.0 * max(radius) * (1 + d.cs.margin)
    d.cs.bb.from_numpy(np.array([1e30] * dim + [-1e30] * dim))
    d.cs.restitution[None] = restitution
    d.cs.max_sweeps[None] = 4
    d.st.x.from_numpy(np.asarray(x, float))
    d.st.x_prev.from_numpy(np.asarray(x_prev, float))
    d.st.v.from_numpy(np.asarray(v, float))
    return P, d


def test_oblique_sphere_collision_in_3d():
    """Two spheres (r = 0.5, masses 2 and 1) meet obliquely in 3D: after the contact pass the
    normal relative velocity is reversed × Cr, the tangential velocities are unchanged and the
    momentum is kept (eqs. 8–9 along the line of centres at the instant of contact)."""
    e, m = 0.6, np.array([2.0, 1.0])
    x_prev = np.array([[0.0, 0.0, 0.0], [1.4, 0.3, -0.2]])
    v = np.array([[1.0, 0.2, 0.1], [-1.5, 0.0, 0.3]])
    x = x_prev + 0.2 * v                     # overlapping by the end of the step (|d1| = 0.95 < 1)
    P, d = contact_device(x, x_prev, v, [0.5, 0.5], m, dim=3, restitution=e)
    run(P, d, stages.loop(P, contacts.collisions_loop))
    # the line of centres at contact: |d0 + τ(d1 − d0)| = 1
    d0, d1 = x_prev[1] - x_prev[0], x[1] - x[0]
    tau = min(np.roots([np.dot(d1 - d0, d1 - d0), 2 * np.dot(d0, d1 - d0), np.dot(d0, d0) - 1.0]).real)
    n = d0 + tau * (d1 - d0)
    n /= np.linalg.norm(n)
    u = d.st.v.to_numpy()
    rel0, rel1 = v[1] - v[0], u[1] - u[0]
    assert np.dot(rel1, n) == pytest.approx(-e * np.dot(rel0, n), rel=1e-12)
    for k in range(2):
        np.testing.assert_allclose(u[k] - np.dot(u[k], n) * n, v[k] - np.dot(v[k], n) * n, atol=1e-14)
    np.testing.assert_allclose(m @ u, m @ v, rtol=1e-13)
    xs = d.st.x.to_numpy()
    assert np.linalg.norm(xs[1] - xs[0]) == pytest.approx(1.0, rel=1e-12)   # separated to touching


@ti.func
def broad_phase(P: ti.template(), d: ti.template(), t, dt, drift_next, opt: ti.template()):
    contacts.build_grid(P, d.st, d.pt, d.cs)
    contacts.find_pairs(P, d.rods, d.cs)


@pytest.mark.parametrize("dim,layout", [(2, "fused"), (3, "fused"), (3, "gather")])
def test_grid_broad_phase_finds_every_near_pair(dim, layout):
    """The grid's half stencil (4 neighbours in 2D, 13 in 3D) finds exactly the pairs a
    brute-force search finds within (r_i + r_j)(1 + margin)."""
    rng = np.random.default_rng(dim)
    n = 300
    x = rng.uniform(0, 4.0, (n, dim))
    r = rng.uniform(0.05, 0.2, n)
    P, d = contact_device(x, x, np.zeros((n, dim)), r, np.ones(n), dim=dim, layout=layout)
    run(P, d, Loop(broad_phase))
    k = int(d.cs.n_pairs[None])
    got = {tuple(sorted(p)) for p in zip(d.cs.pair_i.to_numpy()[:k], d.cs.pair_j.to_numpy()[:k])}
    D = np.linalg.norm(x[:, None] - x[None], axis=-1)
    near = D < (r[:, None] + r[None]) * (1 + d.cs.margin)
    want = {(i, j) for i, j in zip(*np.nonzero(np.triu(near, 1)))}
    assert len(want) > 20 and got == want and k == len(got)


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e300])
def test_broad_phase_with_a_position_that_is_not_finite_finds_no_pairs_and_stays_in_bounds(bad):
    """A run that blows up between two of the runner's checks (taylor2 on the Newton's cradle
    did, then wrote past the grid's cells: a segmentation fault) reaches the contact pass
    with positions that are NaN, infinite or far beyond any grid: no pair, no cell index out of
    bounds, and the next step's grid is whole again once the positions are."""
    rng = np.random.default_rng(7)
    x = rng.uniform(0, 2.0, (40, 2))
    P, d = contact_device(x, x, np.zeros((40, 2)), np.full(40, 0.1), np.ones(40), dim=2)
    xb = x.copy()
    xb[3] = [bad, 0.5]
    d.st.x.from_numpy(xb)
    run(P, d, Loop(broad_phase))
    k = int(d.cs.n_pairs[None])
    assert 3 not in set(d.cs.pair_i.to_numpy()[:k]) | set(d.cs.pair_j.to_numpy()[:k])
    if bad != bad:      # NaN: the bounding box skips it, its cell index is clamped into the grid
        assert int(d.cs.live[None]) == 40
    else:               # an extent beyond 1e30: no grid this step
        assert int(d.cs.live[None]) == 0 and k == 0
    d.cs.n_pairs[None] = 0
    d.st.x.from_numpy(x)                                  # finite again: every near pair back
    run(P, d, Loop(broad_phase))
    D = np.linalg.norm(x[:, None] - x[None], axis=-1)
    want = int(np.triu(D < 0.2 * (1 + d.cs.margin), 1).sum())
    assert int(d.cs.live[None]) == 40 and int(d.cs.n_pairs[None]) == want > 0


# -- the declarations are true (engine/core/access.py) ----------------------------------------
# Every loop run ALONE on a small model whose fields hold generic values: nothing outside its
# declared writes changes (bit for bit), and changing a field outside its declared reads changes
# none of its declared writes.

def truss_doc(collisions=False):
    """5 particles, 7 rods, a pin and a roller; a ramped, a scheduled and a moving load; yield
    limits and damping on every rod (radii and walls when `collisions`)."""
    pos = [(0, 0), (2, 0), (4, 0), (1, 1.5), (3, 1.5)]
    parts = [{"id": f"P{k}", "pos": list(p), "mass": 1.0 + 0.25 * k} for k, p in enumerate(pos)]
    parts[0]["support"], parts[2]["support"] = ["x", "y"], ["y"]
    if collisions:
        for p in parts:
            p["radius"] = 0.6
    pairs = [(0, 1), (1, 2), (0, 3), (3, 1), (1, 4), (4, 2), (3, 4)]
    rods = [{"id": f"R{k}", "nodes": [f"P{i}", f"P{j}"], "EA": 1e5 * (1 + 0.1 * k), "damping": 5.0 + k,
             "yield_tension": 40.0 + k, "yield_compression": 30.0 + k} for k, (i, j) in enumerate(pairs)]
    loads = [{"node": "P3", "force": [3.0, -20.0], "ramp": 1.0},
             {"node": "P4", "force": [-5.0, -10.0], "schedule": [[0, 0], [0.2, 1.0], [1.0, 0.5]]},
             {"moving": {"path": ["P0", "P1", "P2"], "speed": 2.0, "start": 0.1}, "force": [0.0, -15.0]}]
    doc = {"format": "fpm-scene/1", "name": "t", "particles": parts, "rods": rods, "loads": loads,
           "gravity": [0.0, -9.81]}
    if collisions:
        doc["collisions"] = {"restitution": 0.7}
        doc["walls"] = {"box": [-0.5, -0.5, 4.2, 3.0], "ground": -0.2, "restitution": 0.5}
    return doc


def frame_doc():
    """A portal: fixed bases, one rz support, a released girder end, plastic moments, damping and
    a ramped force with a moment."""
    mat = {"type": "beam", "EA": 1e6, "EI": 2e3, "mass_per_length": 2.0, "damping": 50.0, "plastic_moment": 30.0}
    parts = [{"id": "A", "pos": [0.0, 0.0], "support": "fixed"}, {"id": "B", "pos": [0.0, 2.0]},
             {"id": "C", "pos": [3.0, 2.0], "support": ["rz"]}, {"id": "D", "pos": [3.0, 0.0], "support": "fixed"}]
    rods = [{"id": "AB", "nodes": ["A", "B"], "material": "m"},
            {"id": "BC", "nodes": ["B", "C"], "material": "m", "release": ["end"]},
            {"id": "DC", "nodes": ["D", "C"], "material": "m"}]
    loads = [{"node": "B", "force": [20.0, -10.0], "moment": 15.0, "ramp": 1.0}]
    return {"format": "fpm-scene/1", "name": "t", "materials": {"m": mat}, "particles": parts, "rods": rods,
            "loads": loads, "gravity": [0.0, -9.81]}


# Index fields (counts, rod ends, adjacency, load nodes, the contact grid's cells and pairs) are
# declared like any other but never perturbed: a changed index reads out of bounds.
INDEX_FIELDS = {"ctl.n_particles", "ctl.n_rods", "ctl.n_loads", "ctl.n_moving", "ctl.n_path",
                "rods.i", "rods.j", "rods.begin", "rods.end_start", "rods.adj_end", "rods.mat",
                "loads.node", "loads.sched_start", "loads.sched_len", "loads.move_sched_start",
                "loads.move_sched_len", "loads.move_path_start", "loads.move_path_len", "loads.path_node",
                "cs.idx", "cs.n", "cs.live", "cs.max_sweeps", "cs.nc", "cs.cell_count", "cs.cell_start",
                "cs.cell_of", "cs.slot_id", "cs.slot_cell", "cs.pair_i", "cs.pair_j", "cs.pair_start",
                "cs.n_pairs", "bm.n_beams", "bm.beam"}
FLAGS = {"pt.fixed", "rods.tension_only", "ctl.stop_flag", "bm.turn", "bm.rz", "bm.rel"}      # 0/1: perturbed to 1 − value


def all_fields(d):
    out = {f"{g.name}.{k}": v for g in d.groups() for k, v in g.fields().items()}
    if hasattr(d, "bm"):            # a frame's fields (engine/core/kernels/beams.py)
        out |= {f"bm.{k}": v for k, v in vars(d.bm).items() if isinstance(v, (ti.Field, ti.MatrixField))}
    return out


def generic_state(sim, rng):
    """Values that make every branch of the step act: moved positions (rods stretched past yield),
    velocities, accelerations, plastic strains, non-zero buffers and ledgers."""
    f = all_fields(sim.d)
    n, r = sim.model.n_particles, sim.model.n_rods

    def fill(name, scale, shift=0.0):
        a = f[name].to_numpy()
        a[...] = shift + scale * rng.uniform(-1, 1, a.shape)
        return a

    x = f["st.x"].to_numpy()
    x[:n] += rng.uniform(-0.02, 0.02, (n, x.shape[1]))
    f["st.x"].from_numpy(x)
    if "st.x_prev" in f:
        f["st.x_prev"].from_numpy(x - 0.01 * rng.uniform(-1, 1, x.shape))
    for name, scale, shift in (("st.v", 0.5, 0), ("st.a", 3.0, 0), ("out.f", 5.0, 0), ("out.fd", 2.0, 0),
                               ("out.reaction", 4.0, 0), ("out.rod_force", 9.0, 0), ("out.rod_fvec", 6.0, 0),
                               ("out.fext", 3.0, 0), ("led.work_loads", 1.0, 2.0), ("led.diss_damping", 1.0, 2.0),
                               ("led.diss_plastic", 1.0, 2.0), ("led.diss_contacts", 1.0, 2.0),
                               ("ctl.residual", 1.0, 1.5), ("ctl.ke", 1.0, 2.0), ("ctl.ke_prev", 1.0, 2.0)):
        if name in f:
            f[name].from_numpy(fill(name, scale, shift))
    ep = f["st.eps_p"].to_numpy()
    ep[:r] = rng.uniform(-2e-4, 2e-4, r)
    f["st.eps_p"].from_numpy(ep)
    f["ctl.eq_count"][None] = 3
    if "ctl.load_level" in f:       # static mode: the loads' factor (0 before the first increment)
        f["ctl.load_level"][None] = 0.7
    for name, scale, shift in (("bm.theta", 0.05, 0), ("bm.omega", 0.5, 0), ("bm.alpha", 3.0, 0),
                               ("bm.torque", 5.0, 0), ("bm.reaction_m", 4.0, 0), ("bm.M", 6.0, 0),
                               ("bm.beta_p", 0.002, 0), ("bm.work", 1.0, 2.0), ("bm.diss_damping", 1.0, 2.0),
                               ("bm.diss_plastic", 1.0, 2.0)):
        if name in f:
            f[name].from_numpy(fill(name, scale, shift))


def snapshot(fields):
    return {k: v.to_numpy() for k, v in fields.items()}


def restore(fields, snap, names):
    for k in names:
        if fields[k].shape == () and not isinstance(fields[k], ti.MatrixField):
            fields[k][None] = snap[k][()]
        else:
            fields[k].from_numpy(snap[k])


def perturbed(name, a):
    if name in FLAGS:
        return (1 - a).astype(a.dtype)
    if np.issubdtype(a.dtype, np.integer):
        return a + 1
    return (a * 1.25 + 0.125).astype(a.dtype)


def same(a, b):
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def check_loop(sim, lp, t, dt, perturb=None):
    """The two checks for one loop (each kernel launch costs ~3 ms here: the perturbed runs
    restore only what changed and read back only the declared writes)."""
    P, d = sim.plan, sim.d
    fields = all_fields(d)
    unknown = (lp.reads | lp.writes) - set(fields)
    assert not unknown, f"{lp.name} declares fields the device does not have: {sorted(unknown)}"
    base = snapshot(fields)
    stages.run_alone(P, d, (lp,), t, dt)
    after = snapshot(fields)
    changed = {k for k in fields if not same(base[k], after[k])}
    assert changed <= lp.writes, f"{lp.name} wrote {sorted(changed - lp.writes)}, not in its declared writes"
    for k in sorted((perturb or set(fields)) - lp.reads - INDEX_FIELDS):
        restore(fields, base, changed)
        restore(fields, {k: perturbed(k, base[k])}, [k])
        stages.run_alone(P, d, (lp,), t, dt)
        moved = {w for w in lp.writes if w != k and not same(fields[w].to_numpy(), after[w])}
        assert not moved, f"{lp.name}: changing {k} (not declared read) changed {sorted(moved)}"
        restore(fields, base, [k])
    restore(fields, base, changed)
    return changed


# the default tier checks both layouts, both integrators, the merged opening, the one-pass
# gather with the residual, and contacts; the heavy tier the rest of the matrix (each case
# compiles its loops alone: 6–12 s)
HEAVY = pytest.mark.heavy
CASES = [("fused", "verlet", {}), ("gather", "verlet", {}), ("gather", "verlet", {"stop_equilibrium": True}),
         ("fused", "taylor2", {"collisions": True}),
         pytest.param("fused", "taylor2", {}, marks=HEAVY), pytest.param("gather", "taylor2", {}, marks=HEAVY),
         pytest.param("fused", "verlet", {"static": True}, marks=HEAVY),
         pytest.param("fused", "verlet", {"collisions": True}, marks=HEAVY),
         ("fused", "verlet", {"frame": True}), pytest.param("fused", "verlet", {"frame": True, "static": True}, marks=HEAVY)]


def truss_sim(layout, integrator, kw):
    from engine.core.simulation import Simulation
    from engine.model.model import build_model
    from engine.model.scene import parse_scene
    kw = dict(kw)
    collisions = kw.pop("collisions", False)
    doc = frame_doc() if kw.pop("frame", False) else truss_doc(collisions)
    model = build_model(parse_scene(doc, "t.yaml"))
    effects = {"gravity", "loads", "rods", "plasticity", "damping"} | ({"collisions", "walls"} if collisions else set())
    sim = Simulation(model, frozenset(effects), integrator, dt=1e-3, layout=layout, **kw)
    assert sim.plan.layout == layout and (sim.plan.has_collisions, sim.plan.has_walls) == (collisions, collisions)
    generic_state(sim, np.random.default_rng(5))
    return sim


@pytest.mark.parametrize("layout,integrator,kw", CASES)
def test_every_loop_reads_and_writes_only_what_it_declares(layout, integrator, kw):
    sim = truss_sim(layout, integrator, kw)
    lists = [stages.step_loops(sim.plan)]
    if layout == "gather" and not kw:
        lists.append(stages.force_loops(sim.plan, "refresh"))     # the one-pass gather, write off
    if layout == "fused" and integrator == "verlet" and kw in ({}, {"frame": True}):
        lists.append(stages.force_loops(sim.plan, "prime"))
        lists.append(stages.force_loops(sim.plan, "refresh"))
    changed = set()
    for loops in lists:
        for lp in loops:
            changed |= check_loop(sim, lp, t=0.35, dt=1e-3)
    # the generic values make every effect act (else its declarations would go unchecked)
    acts = {"st.eps_p", "led.diss_plastic", "led.diss_damping", "led.work_loads"}
    if kw.get("frame"):             # its rods yield in bending only
        acts = acts - {"st.eps_p", "led.diss_plastic"} | {"bm.beta_p", "bm.diss_plastic", "bm.diss_damping",
                                                           "bm.work", "bm.reaction_m"}
    if kw.get("collisions"):
        acts |= {"led.diss_contacts"}
    assert acts <= changed, sorted(acts - changed)


def test_the_declaration_check_can_fail():
    """A loop whose declaration leaves out a field it reads (the damping's st.v), or one it
    writes (the damping ledger), is caught, naming the loop and the field."""
    sim = truss_sim("fused", "verlet", {})
    rods = next(lp for lp in stages.step_loops(sim.plan) if lp.run is forces.scatter_loop)

    def without(lp, stage_name, reads=(), writes=()):
        st = tuple(s._replace(reads=s.reads - set(reads), writes=s.writes - set(writes))
                   if s.name == stage_name else s for s in lp.stages)
        return lp._replace(stages=st)
    no_v = without(rods, "eval_rod_damping", reads={"st.v"})
    assert "st.v" not in no_v.reads                       # no other stage of the loop lists it
    with pytest.raises(AssertionError, match=r"eval_rod_forces\+plasticity\+eval_rod_damping: changing st\.v"):
        check_loop(sim, no_v, t=0.35, dt=1e-3, perturb={"st.v", "st.x"})
    with pytest.raises(AssertionError, match=r"wrote \['led\.diss_damping'\]"):
        check_loop(sim, without(rods, "eval_rod_damping", writes={"led.diss_damping"}), t=0.35, dt=1e-3)


# -- the order of the step lists ---------------------------------------------------------------
def plans():
    """Every layout × integrator × mode × effect set that choose_plan accepts (no device)."""
    import itertools
    eff = ["gravity", "loads", "rods", "plasticity", "damping", "collisions", "walls"]
    for bits in itertools.product([0, 1], repeat=len(eff)):
        effects = frozenset(e for e, b in zip(eff, bits) if b)
        for integ, layout, (track, static), beams in itertools.product(
                ("verlet", "taylor2", "euler"), ("fused", "gather", "atomic"),
                ((False, False), (True, False), (True, True)), (False, True)):
            model = SimpleNamespace(n_particles=3, n_rods=2, dim=2, walls={"box": [0, 0, 1, 1], "ground": 0},
                                    beams=object() if beams else None)
            try:
                yield choose_plan(model, effects, integ, "f64", layout, track, static, arch=ti.x64)
            except ValueError:          # frames off the fused layout, taylor2 on frames …
                continue


def test_every_step_list_reads_a_per_step_quantity_only_after_it_is_written():
    checked = 0
    for P in plans():
        lists = {"step": stages.step_loops(P), "after opening": stages.step_loops(P, opening_done=True)}
        if P.has_forces:
            lists |= {"prime": stages.force_loops(P, "prime"), "refresh": stages.force_loops(P, "refresh")}
        for what, loops in lists.items():
            assert stages.order_problems(loops) == [], (what, P.layout, P.integrator.name, sorted(P.effects))
            checked += 1
    assert checked > 3000


def test_the_order_check_can_fail():
    """Lists put out of order are caught, with both loops named: the loads added before the
    forces are cleared, the update before the rod forces are in, the particles gathering rod
    forces not yet stored, and Verlet's opening kick without its a_n carried over."""
    P, _ = tiny({"gravity", "loads", "rods"}, integrator="taylor2")
    clear, loads, rods, update = stages.step_loops(P)
    assert [lp.name for lp in (clear, loads, rods, update)] == [
        "clear_forces+eval_gravity", "eval_loads", "eval_rod_forces", "apply_supports+integrate_taylor2"]
    assert stages.order_problems([loads, clear, rods, update]) == [
        "eval_loads (stage eval_loads) reads out.f before clear_forces+eval_gravity (stage clear_forces) "
        "writes it for this step"]
    assert stages.order_problems([clear, loads, update, rods]) == [
        "apply_supports+integrate_taylor2 (stage apply_supports) reads out.f before eval_rod_forces "
        "(stage eval_rod_forces) writes it for this step"]
    assert stages.order_problems([clear, rods, loads, update]) == []     # adding in either order is fine
    Pv, _ = tiny({"gravity", "rods"}, integrator="verlet", layout="gather")
    v = stages.step_loops(Pv)                             # kick_drift, eval_rods_store, gather_particles+…
    assert stages.order_problems([v[0], v[2], v[1]]) == [
        "gather_particles+eval_gravity+apply_supports+kick+kick_drift_next (stage gather_particles) "
        "reads out.rod_fvec before eval_rods_store (stage eval_rods_store) writes it for this step"]
    uncarried = [v[0]._replace(stages=tuple(s._replace(carried=frozenset()) for s in v[0].stages))] + v[1:]
    assert stages.order_problems(uncarried) == [
        "kick_drift (stage kick_drift) reads st.a before gather_particles+eval_gravity+apply_supports+kick+"
        "kick_drift_next (stage apply_supports) writes it for this step"]
