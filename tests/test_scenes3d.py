"""The shipped 3D scenes: each passes `fpm check` (stable, m + r − 3j) and its direct-stiffness
solution carries the load; the tripod against its joint's hand solution; the dome's drifted snow
makes exactly one member yield before the full load (an event-to-event elastic–plastic analysis)."""
import json

import numpy as np
import pytest

from engine.analysis import statics, stiffness_sparse
from engine.model.model import build_model
from tests.conftest import load, scene_path
from tools import cli

SCENES3D = {"tripod.yaml": (0, 3), "transmission_tower.yaml": (23, 80), "geodesic_dome.yaml": (7, 55),
            "space_frame_roof.yaml": (13, 136)}


@pytest.mark.parametrize("name", sorted(SCENES3D))
def test_check_and_direct_stiffness(tmp_path, name):
    out = tmp_path / "c.json"
    assert cli.main(["check", scene_path(name), "-o", str(out)]) == 0
    c = json.loads(out.read_text())
    m = build_model(load(name))
    degree, rods = SCENES3D[name]
    assert (c["dimension"], c["stable"], c["indeterminacy"], c["rods"]) == (3, True, degree, rods)
    assert c["indeterminacy"] == c["rods"] + c["restraints"] - 3 * c["joints"]
    s = statics.solve(m)
    F = m.external_force(np.inf)           # full loads and gravity
    scale = np.abs(F).max()
    assert np.abs(s["reaction"].sum(axis=0) + F.sum(axis=0)).max() <= 1e-9 * scale
    assert np.abs(np.cross(m.x0, s["reaction"]).sum(axis=0) + np.cross(m.x0, F).sum(axis=0)).max() \
        <= 1e-8 * scale * np.abs(m.x0).max()
    sp = stiffness_sparse.solve(m, F)
    assert np.abs(sp["N"] - s["N"]).max() <= 1e-9 * np.abs(s["N"]).max()


def test_tripod_scene_against_the_joint_equilibrium():
    m = build_model(load("tripod.yaml"))
    D = m.particle_ids.index("D")
    P = m.external_force(np.inf)[D]        # 2 kN sideways, 20 kN down, the apex's weight
    U = np.stack([(m.x0[k] - m.x0[D]) / np.linalg.norm(m.x0[k] - m.x0[D]) for k in range(3)], axis=1)
    hand = np.linalg.solve(U, -P)          # Σ N_k u_k + P = 0 (tension +)
    N = statics.solve(m)["N"]
    assert np.abs(N - hand).max() <= 1e-6 * np.abs(hand).max()
    assert (N < 0).all()                   # every leg in compression


def event_to_event(model, F):
    """Elastic–perfectly plastic truss under the proportional load λ·F, λ: 0 → 1 (linear steps
    between yield events; a rod on its limit carries its yield force and takes no increment).
    Returns [(λ, rod index)] of the yield events and the rod forces at λ = 1."""
    N = np.zeros(model.n_rods)
    lam, events, plastic = 0.0, [], set()
    while True:
        active = np.array([k for k in range(model.n_rods) if k not in plastic])
        dN = statics.solve(model, F, rods=active)["N"]
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(dN > 0, (model.yield_tension - N) / dN,
                            np.where(dN < 0, (-model.yield_compression - N) / dN, np.inf))
        room[list(plastic)] = np.inf
        k = int(np.argmin(room))
        if lam + room[k] >= 1.0:
            return events, N + (1.0 - lam) * dN
        lam += room[k]
        N = N + room[k] * dN
        events.append((lam, k))
        plastic.add(k)


def test_dome_one_member_yields_at_the_intended_load():
    sc = load("geodesic_dome.yaml")
    m = build_model(sc)
    events, N = event_to_event(m, m.external_force(np.inf))
    assert len(events) == 1
    lam, k = events[0]
    assert m.rod_ids[k] in sc.description and lam == pytest.approx(0.90, abs=0.005)
    # the rest stay elastic at the full load, with a margin (a dynamic run overshoots a little)
    util = np.abs(N) / np.where(N > 0, m.yield_tension, m.yield_compression)
    assert np.delete(util, k).max() <= 0.8
    assert N[k] == pytest.approx(-m.yield_compression[k], rel=1e-12)
