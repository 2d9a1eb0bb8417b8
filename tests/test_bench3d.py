"""The 3D braced lattice of `fpm bench` (tools/scene_gen.lattice3d, tools/bench3d.py): rigid,
carrying its loads, and the interleaved 3D/2D table on tiny sizes."""
import numpy as np
import pytest

from engine.analysis import statics
from engine.analysis.check import check_structure
from tools.bench3d import bench_3d, lattice3d_model, markdown_3d
from tools.scene_gen import lattice3d


def test_lattice3d_counts_and_rigidity(tmp_path):
    nx, ny, nz = 3, 2, 4
    d = lattice3d(nx, ny, nz)
    nodes = (nx + 1) * (ny + 1) * (nz + 1)
    edges = nx * (ny + 1) * (nz + 1) + (nx + 1) * ny * (nz + 1) + (nx + 1) * (ny + 1) * nz
    faces = nx * ny * (nz + 1) + nx * (ny + 1) * nz + (nx + 1) * ny * nz
    assert d["particle_pos"].shape == (nodes, 3) and len(d["rod_nodes"]) == edges + faces
    assert len(np.unique(np.sort(d["rod_nodes"], axis=1), axis=0)) == len(d["rod_nodes"])    # no rod twice
    L = np.linalg.norm(d["particle_pos"][d["rod_nodes"][:, 1]] - d["particle_pos"][d["rod_nodes"][:, 0]], axis=1)
    assert set(np.round(L ** 2, 12)) == {1.0, 2.0}         # edges and face diagonals only
    assert d["particle_support"].sum() == 3 * (nx + 1) * (ny + 1)   # the bottom layer pinned
    m, _ = lattice3d_model(3, str(tmp_path))
    c = check_structure(m)
    assert c.stable and c.indeterminacy == m.n_rods + 3 * 16 - 3 * m.n_particles
    s = statics.solve(m)                    # a rigid lattice: its reactions carry the loads
    F = np.zeros((m.n_particles, 3))
    np.add.at(F, m.load_node, m.load_force)
    assert np.abs(s["reaction"].sum(axis=0) + F.sum(axis=0)).max() <= 1e-9 * np.abs(F).sum()


def test_bench_3d_row_tiny(tmp_path, ti):
    rows = bench_3d(((4, 4), 2), 1, str(tmp_path), lambda s: None, layouts=("auto",))
    (r,) = rows
    assert r["rods_3d"] == len(lattice3d(2, 2, 2)["rod_nodes"]) == 90 and r["rods_2d"] == 4 * 5 * 2 + 16
    assert r["rate_2d"] > 0 and r["rate_3d"] > 0 and r["ratio"] == pytest.approx(r["rate_3d"] / r["rate_2d"])
    md = "\n".join(markdown_3d(rows))
    assert "3D / 2D" in md and f"{r['rods_3d']:,} rods" in md
