"""The Taichi engine on 3D scenes, against the oracles that already hold in 3D: the 2D run of the
same truss (set in a vertical plane of space), the direct-stiffness solution of a space truss of
≥ 50 rods, the tripod's joint equilibrium, the dome's single yield. Skipped while the engine's
vector width is 2 only (engine/run/runner.py: ENGINE_DIMS); they run as soon as 3 is in it."""
import copy

import numpy as np
import pytest
import yaml

from engine.analysis import statics
from engine.run.runner import ENGINE_DIMS
from engine.model.scene import parse_scene
from tests.conftest import load, scene_path, simulate
from tests.test_reference3d import in_vertical_plane

pytestmark = pytest.mark.skipif(3 not in ENGINE_DIMS, reason="the engine steps 2D scenes only so far")


@pytest.mark.parametrize("name", ["hyperstatic_square.yaml", "pratt_bridge.yaml"])
def test_planar_truss_in_space_runs_as_in_the_plane(name):
    doc2 = yaml.safe_load(open(scene_path(name)))
    sc2 = parse_scene(copy.deepcopy(doc2), name)
    sc3 = parse_scene(in_vertical_plane(doc2), name)
    m2, st2, out2 = simulate(sc2)
    m3, st3, out3 = simulate(sc3)
    assert out3.status == out2.status and out3.steps == out2.steps
    x2, x3 = out2.state.x, out3.state.x
    assert np.abs(x3[:, [0, 2]] - x2).max() <= 1e-12 * np.abs(x2).max()
    F2, F3 = out2.derived["rod_force"], out3.derived["rod_force"]
    assert np.abs(F3 - F2).max() <= 1e-9 * np.abs(F2).max()


@pytest.mark.parametrize("name", ["space_frame_roof.yaml", "transmission_tower.yaml", "tripod.yaml"])
def test_space_truss_against_direct_stiffness(name):
    """Forces within 0.2% of the largest, reactions summing to the load (small displacements)."""
    m, st, out = simulate(name)
    assert out.status == "equilibrium"
    s = statics.solve(m)
    F = out.derived["rod_force"]
    assert m.n_rods >= 50 or name == "tripod.yaml"
    assert np.abs(F - s["N"]).max() <= 2e-3 * np.abs(s["N"]).max()
    R = np.where(m.support, out.derived["reaction"], 0.0)
    load = m.external_force(np.inf)
    assert np.abs(R.sum(axis=0) + load.sum(axis=0)).max() <= 2e-3 * np.abs(load).max()


def test_dome_one_member_yields():
    sc = load("geodesic_dome.yaml")
    m, st, out = simulate(sc)
    plastic = [m.rod_ids[k] for k in np.flatnonzero(out.state.eps_p != 0)]
    assert len(plastic) == 1 and plastic[0] in sc.description
