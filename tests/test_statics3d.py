"""Direct stiffness, the structure check and influence lines in 3D (docs/numerics.md: m + r − 3j, six
rigid-body motions), against hand solutions and the 2D answers of a planar truss set in space."""
import copy

import numpy as np
import pytest
import yaml

from engine.analysis import statics, stiffness_sparse
from engine.analysis.check import check_structure
from engine.lessons.influence import influence
from engine.model.model import build_model
from engine.model.scene import parse_scene
from tests.conftest import scene_path

STEEL = {"EA": 2.0e8, "mass_per_length": 0.0}


def scene3d(particles, rods, loads, name="s.yaml"):
    doc = {"format": "fpm-scene/1", "dimension": 3, "materials": {"steel": dict(STEEL)},
           "particles": particles, "loads": loads,
           "rods": [{"id": f"{a}{b}" if len(r) == 2 else r[2], "nodes": [a, b], "material": "steel"}
                    for r in rods for a, b in [r[:2]]]}
    return build_model(parse_scene(doc, name))


def tripod(apex, load):
    feet = {"A": [2.0, 0.0, 0.0], "B": [-1.0, 1.7, 0.0], "C": [-0.8, -1.5, 0.3]}
    parts = [{"id": k, "pos": v, "support": "pin"} for k, v in feet.items()]
    parts.append({"id": "D", "pos": apex, "mass": 1.0})
    return scene3d(parts, [("A", "D"), ("B", "D"), ("C", "D")], [{"node": "D", "force": load}])


def test_tripod_against_the_joint_equilibrium():
    """Joint D: Σ N_k u_k + P = 0 with u_k the unit vector from D towards foot k (tension +):
    three equations, three unknowns, solved here by Cramer's rule."""
    P = np.array([3.0e3, -1.2e3, -2.0e4])
    m = tripod([0.2, 0.1, 2.5], P.tolist())
    U = np.stack([(m.x0[k] - m.x0[3]) / np.linalg.norm(m.x0[k] - m.x0[3]) for k in range(3)], axis=1)
    det = np.linalg.det(U)
    hand = np.array([np.linalg.det(np.column_stack([-P if c == k else U[:, c] for c in range(3)])) / det
                     for k in range(3)])
    s = statics.solve(m)
    assert np.abs(s["N"] - hand).max() <= 1e-6 * np.abs(hand).max()
    assert np.allclose(s["reaction"][:3].sum(axis=0), -P, rtol=0, atol=1e-9 * np.abs(P).max())
    # each foot's reaction is its leg's force along the leg
    for k in range(3):
        assert np.allclose(s["reaction"][k], hand[k] * U[:, k], rtol=0, atol=1e-6 * np.abs(hand).max())
    c = check_structure(m)
    assert (c.dimension, c.joints, c.rods, c.restraints, c.indeterminacy, c.stable) == (3, 4, 3, 9, 0, True)
    assert c.message == "stable, statically determinate"


def test_symmetric_tripod_closed_form():
    """Feet on a circle of radius a, apex h above its centre, vertical load P: N = −P·L/(3h)."""
    a, h, P = 1.5, 3.0, 9.0e3
    parts = [{"id": f"F{k}", "pos": [a * np.cos(2 * np.pi * k / 3), a * np.sin(2 * np.pi * k / 3), 0.0],
              "support": ["x", "y", "z"]} for k in range(3)] + [{"id": "D", "pos": [0, 0, h], "mass": 1}]
    m = scene3d(parts, [(f"F{k}", "D") for k in range(3)], [{"node": "D", "force": [0, 0, -P]}])
    N = statics.solve(m)["N"]
    assert np.abs(N / (-P * np.hypot(a, h) / (3 * h)) - 1).max() <= 1e-9


def tower(levels=6, width=2.0, height=1.5, base_ring=False):
    """A square lattice tower: four corner posts, a ring and one plan diagonal per level, one
    face diagonal per face and bay; the four feet pinned. 13 rods a bay (5 more: a base ring)."""
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    parts, rods = [], []
    for lv in range(levels + 1):
        taper = 1.0 - 0.05 * lv
        for c, (i, j) in enumerate(corners):
            x = (i - 0.5) * width * taper
            y = (j - 0.5) * width * taper
            p = {"id": f"N{lv}{c}", "pos": [x, y, lv * height]}
            if lv == 0:
                p["support"] = "pin"
            else:
                p["mass"] = 1.0
            parts.append(p)
        if lv == 0:
            if base_ring:
                rods += [(f"N0{c}", f"N0{(c + 1) % 4}") for c in range(4)] + [("N00", "N02")]
            continue
        for c in range(4):
            rods.append((f"N{lv - 1}{c}", f"N{lv}{c}"))                 # posts
            rods.append((f"N{lv}{c}", f"N{lv}{(c + 1) % 4}"))           # ring
            a, b = (f"N{lv - 1}{c}", f"N{lv}{(c + 1) % 4}") if lv % 2 else (f"N{lv}{c}", f"N{lv - 1}{(c + 1) % 4}")
            rods.append((a, b))                                        # face diagonals, alternating
        rods.append((f"N{lv}0", f"N{lv}2"))                             # plan diagonal
    loads = [{"node": f"N{levels}0", "force": [12e3, 3e3, -20e3]},
             {"node": f"N{levels}2", "force": [8e3, 0, -20e3]},
             {"node": f"N{levels // 2}1", "force": [0, -5e3, 0]}]
    return scene3d(parts, rods, loads)


def test_space_truss_reactions_and_equilibrium():
    m = tower()
    assert m.n_rods >= 50
    c = check_structure(m)
    assert c.stable and c.indeterminacy == m.n_rods + 12 - 3 * m.n_particles
    s = statics.solve(m)
    F = m.external_force(np.inf)
    R = s["reaction"]
    scale = np.abs(F).max()
    # the reactions carry the load: forces and moments about the origin
    assert np.abs(R.sum(axis=0) + F.sum(axis=0)).max() <= 1e-9 * scale
    assert np.abs(np.cross(m.x0, R).sum(axis=0) + np.cross(m.x0, F).sum(axis=0)).max() <= 1e-8 * scale
    # every free joint in equilibrium: the rod forces (tension +) plus its load
    d = m.x0[m.rod_nodes[:, 1]] - m.x0[m.rod_nodes[:, 0]]
    e = d / np.linalg.norm(d, axis=1)[:, None]
    net = F + R
    np.add.at(net, m.rod_nodes[:, 0], s["N"][:, None] * e)
    np.add.at(net, m.rod_nodes[:, 1], -s["N"][:, None] * e)
    assert np.abs(net).max() <= 1e-8 * scale
    # the sparse solver (assembled another way) gives the same forces
    sp = stiffness_sparse.solve(m, F)
    assert np.abs(sp["N"] - s["N"]).max() <= 1e-9 * np.abs(s["N"]).max()


def test_six_rigid_body_motions_of_a_free_space_truss():
    m = tower(levels=2, base_ring=True)
    free = m.with_changes(support=np.zeros_like(m.support))
    c = check_structure(free)
    rigid = [k for k in c.mechanisms if k.kind == "rigid-body"]
    assert c.count == 6 and len(rigid) == 6 and not c.stable
    words = " ".join(k.description for k in rigid)
    for a in "xyz":
        assert f"translate along {a}" in words
    assert words.count("rotate about an axis") == 3


def test_a_loose_apex_is_a_mechanism():
    parts = [{"id": "A", "pos": [0, 0, 0], "support": "pin"}, {"id": "B", "pos": [2, 0, 0], "support": "pin"},
             {"id": "D", "pos": [1, 0, 2], "mass": 1}]
    c = check_structure(scene3d(parts, [("A", "D"), ("B", "D")], []))
    assert not c.stable and c.indeterminacy == 2 + 6 - 9 and c.count == 1
    # both pins lie on the x axis: the legs turn about it as one rigid part (D moves along y)
    assert c.mechanisms[0].kind == "rigid-body"
    assert c.mechanisms[0].description == "free to rotate about an axis along x through A"
    assert {k: np.abs(v).tolist() for k, v in c.mechanisms[0].mode.items()} == {"D": [0.0, 1.0, 0.0]}


# -- a planar truss set in space gives the planar answer ------------------------------------------------
def rotation(axis, angle):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def spatial_copy(doc2, R, offset=(0.0, 0.0, 0.0)):
    """The 2D scene `doc2` placed in the plane R·(x, y, 0) + offset. Pinned supports stay pins; a
    roller (one restrained component) becomes a rod along its rotated direction to a pinned
    anchor; every joint gets a rod normal to the plane to a pinned anchor (out of plane, first
    order, such a rod takes no in-plane load); anchor rods are 1e6 times as stiff as the truss's."""
    doc = copy.deepcopy(doc2)
    doc["dimension"] = 3
    put = lambda v: (R @ np.array([float(v[0]), float(v[1]), 0.0]) + offset).tolist()
    turn = lambda v: (R @ np.array([float(v[0]), float(v[1]), 0.0])).tolist()
    mat = next(iter(doc["materials"]))
    normal = R[:, 2]
    anchors = []
    for p in doc["particles"]:
        x3 = put(p["pos"])
        sup = p.pop("support", [])
        sup = ["x", "y"] if sup in ("pin", True) else ([sup] if isinstance(sup, str) else list(sup))
        p["pos"] = x3
        if len(sup) == 2:
            p["support"] = "pin"
            continue
        for k, (q, v) in enumerate([("n", normal)] + [(c, R[:, "xy".index(c)]) for c in sup]):
            aid = f"{p['id']}_{q}"
            anchors.append({"id": aid, "pos": (np.array(x3) + 1.5 * v).tolist(), "support": "pin"})
            doc["rods"].append({"id": aid, "nodes": [p["id"], aid], "material": mat,
                                "EA": 1e6 * float(doc["materials"][mat]["EA"])})
    doc["particles"] += anchors
    for ld in doc.get("loads", []):
        ld["force"] = turn(ld["force"])
    doc.pop("gravity", None)
    return doc


@pytest.mark.parametrize("name", ["pratt_bridge.yaml", "hyperstatic_square.yaml"])
def test_planar_truss_in_a_tilted_plane_gives_the_2d_forces(name):
    doc2 = yaml.safe_load(open(scene_path(name)))
    doc2.pop("gravity", None)
    m2 = build_model(parse_scene(copy.deepcopy(doc2), name))
    s2 = statics.solve(m2)
    N2 = s2["N"]
    R = rotation([1.0, 2.0, 3.0], 0.7)
    m3 = build_model(parse_scene(spatial_copy(doc2, R, (3.0, -1.0, 2.0)), name))
    assert m3.dim == 3
    s3 = statics.solve(m3)
    n = len(N2)
    # determinate: the anchor rods' stiffness cannot matter (round-off of a K_ff whose
    # stiffnesses span 1e6: 3e-9 of the largest force measured); indeterminate: a roller as a
    # 1e6 times stiffer rod agrees to about that ratio
    tol = 1e-8 if name == "pratt_bridge.yaml" else 1e-5
    big = np.abs(N2).max()
    assert np.abs(s3["N"][:n] - N2).max() <= tol * big
    for k, rid in enumerate(m3.rod_ids[n:], start=n):
        node, c = rid.rsplit("_", 1)
        want = 0.0 if c == "n" else s2["reaction"][m2.particle_ids.index(node), "xy".index(c)]
        assert abs(s3["N"][k] - want) <= tol * big, rid   # out of plane idle; a roller rod = its reaction
    c2, c3 = check_structure(m2), check_structure(m3)
    assert c3.stable and c2.stable


def test_planar_truss_in_a_vertical_plane_same_forces_and_influence_line():
    """(x, y) → (x, 0, y), a quarter turn about x, y restrained everywhere: the 3D forces and the
    influence line of a unit load downward (−z) equal the 2D ones (down −y) to round-off."""
    doc2 = yaml.safe_load(open(scene_path("hyperstatic_square.yaml")))
    R = rotation([1, 0, 0], np.pi / 2)
    doc = copy.deepcopy(doc2)
    doc["dimension"] = 3
    for p in doc["particles"]:
        p["pos"] = [p["pos"][0], 0.0, p["pos"][1]]
        sup = p.get("support", [])
        sup = ["x", "y"] if sup in ("pin", True) else ([sup] if isinstance(sup, str) else list(sup))
        p["support"] = sorted({"xy"[0] if c == "x" else "z" for c in sup} | {"y"})
        if "vel" in p:
            p["vel"] = [p["vel"][0], 0.0, p["vel"][1]]
    for ld in doc.get("loads", []):
        ld["force"] = [ld["force"][0], 0.0, ld["force"][1]]
    if "gravity" in doc:
        doc["gravity"] = [doc["gravity"][0], 0.0, doc["gravity"][1]]
    m2 = build_model(parse_scene(copy.deepcopy(doc2), "sq.yaml"))
    m3 = build_model(parse_scene(doc, "sq.yaml"))
    assert np.allclose(m3.x0, m2.x0 @ R[:, :2].T, atol=1e-15)
    s2, s3 = statics.solve(m2), statics.solve(m3)
    assert np.abs(s3["N"] - s2["N"]).max() <= 1e-9 * np.abs(s2["N"]).max()
    assert np.abs(s3["reaction"][:, [0, 2]] - s2["reaction"]).max() <= 1e-9 * np.abs(s2["reaction"]).max()
    c2, c3 = check_structure(m2), check_structure(m3)
    assert (c3.indeterminacy, c3.stable) == (c2.indeterminacy, c2.stable) == (1, True)
    path = ["A", "B"]
    i2 = influence(m2, "CD", path, engine=False)
    i3 = influence(m3, "CD", path, engine=False)
    assert i3["positions"] == i2["positions"]
    assert np.abs(np.subtract(i3["exact"], i2["exact"])).max() <= 1e-9 * np.abs(i2["exact"]).max()
    assert np.abs(i2["exact"]).max() > 0.1
