"""The structure check's words do not depend on round-off (docs/numerics.md, "tie rules").

Symmetric structures put several joints at exactly the same distance from a rotation's centre or
axis, and several components at the same largest amplitude. Which one a description names must
follow the documented rule — a supported joint first, then the first in scene order — in every
orientation of the structure, and a perturbation of round-off size (which is what another LAPACK
build amounts to) must not change a word.
"""
import itertools

import numpy as np
import pytest

import engine.analysis.check as check
from engine.analysis.check import check_structure
from tests.test_check import truss
from tests.test_statics3d import rotation, scene3d


def cube_rotations():
    """The 24 proper rotations that map the coordinate axes onto themselves."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            R = np.zeros((3, 3))
            for i, (j, s) in enumerate(zip(perm, signs)):
                R[i, j] = s
            if np.linalg.det(R) > 0:
                out.append(R)
    return out


ORIENTATIONS = cube_rotations() + [rotation((1, 2, 3), 0.7), rotation((1, 1, 0), np.pi / 4),
                                   rotation((0, 0, 1), np.pi / 4)]
NOISE = [None, 1e-13, -1e-13]     # relative perturbations of round-off size


def jitter(x, eps, seed):
    if eps is None:
        return np.asarray(x, float).tolist()
    r = np.random.default_rng(seed).standard_normal(np.shape(x))
    return (np.asarray(x, float) * (1 + eps * r)).tolist()


@pytest.fixture(params=["dense", "sparse"])
def path(request, monkeypatch):
    if request.param == "sparse":
        monkeypatch.setattr(check, "DENSE_DOF", 0)
    return request.param


def loose_apex(R, order, eps):
    """Two pins on one line and an apex held by two legs: the legs turn about the line."""
    pts = {"A": [0.0, 0.0, 0.0], "B": [2.0, 0.0, 0.0], "D": [1.0, 0.0, 2.0]}
    parts = []
    for k, name in enumerate(order):
        p = jitter(R @ np.array(pts[name]) + 0.5, eps, k)
        parts.append({"id": name, "pos": p, **({"support": "pin"} if name != "D" else {"mass": 1})})
    return check_structure(scene3d(parts, [("A", "D"), ("B", "D")], []))


@pytest.mark.parametrize("k", range(len(ORIENTATIONS)))
def test_an_axis_through_two_pins_names_the_first_listed(k, path):
    R = ORIENTATIONS[k]
    for order, first in ((("A", "B", "D"), "A"), (("B", "A", "D"), "B"), (("D", "B", "A"), "B")):
        words, modes = set(), set()
        for eps in NOISE:
            c = loose_apex(R, order, eps)
            assert c.count == 1 and c.mechanisms[0].kind == "rigid-body"
            words.add(c.mechanisms[0].description)
            modes.add(tuple(np.round(c.mechanisms[0].mode["D"], 6)))
        assert len(words) == 1 and len(modes) == 1, (words, modes)
        assert words.pop().endswith(f"through {first}")


@pytest.mark.parametrize("k", range(len(ORIENTATIONS)))
def test_a_pinned_tetrahedron_turns_about_its_pin(k, path):
    """Pinned at A, each rotation axis through A also passes through one of B, C, D (unsupported):
    the supported joint is named."""
    R = ORIENTATIONS[k]
    base = {"A": [0, 0, 0], "B": [1, 0, 0], "C": [0, 1, 0], "D": [0, 0, 1]}
    for eps in NOISE:
        parts = [{"id": n, "pos": jitter(R @ np.array(p, float), eps, i),
                  **({"support": "pin"} if n == "A" else {"mass": 1})} for i, (n, p) in enumerate(base.items())]
        rods = [("A", "B"), ("A", "C"), ("A", "D"), ("B", "C"), ("B", "D"), ("C", "D")]
        c = check_structure(scene3d(parts, rods, []))
        assert c.count == 3
        assert all(m.description.endswith("through A") for m in c.mechanisms), [m.description for m in c.mechanisms]


@pytest.mark.parametrize("angle", [0, 90, 180, 270, 30, 45, -60])
@pytest.mark.parametrize("mirror", [False, True])
def test_a_free_square_turns_about_its_first_joint(angle, mirror, path):
    """A free square: every joint is equally near the centroid, so the first in scene order is
    the centre named, whatever the orientation; the translations are along x and y."""
    t = np.radians(angle)
    Rm = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    if mirror:
        Rm = Rm @ np.diag([1.0, -1.0])
    seen = set()
    for eps in NOISE:
        pts = [(n, *jitter(Rm @ np.array(p, float), eps, i)) for i, (n, p) in
               enumerate((("P", (0, 0)), ("Q", (1, 0)), ("R", (1, 1)), ("S", (0, 1))))]
        c = check_structure(truss([(n, x, y, "") for n, x, y in pts], ["PQ", "QR", "RS", "SP", "PR"]))
        seen.add(tuple(m.description for m in c.mechanisms))
    assert seen == {("free to translate along x", "free to translate along y", "free to rotate about P")}


def test_a_symmetric_mechanism_names_the_first_of_equal_nodes(path):
    """Two nodes hang loose by one rod each, symmetric about the truss's axis: each internal
    mode moves one of them; the names and normalised modes are the same under round-off noise."""
    seen = set()
    for eps in NOISE:
        pts = [("A", 0, 0, "xy"), ("B", 2, 0, "xy"), ("C", 1, 1, "")]
        pts = [(n, *jitter([x, y], eps, i), s) for i, (n, x, y, s) in enumerate(pts)]
        pts += [("E", *jitter([0.0, 2.0], eps, 9), ""), ("F", *jitter([2.0, 2.0], eps, 10), "")]
        c = check_structure(truss(pts, ["AC", "BC", "CE", "CF"]))
        seen.add(tuple((m.description, tuple(sorted((k, tuple(v)) for k, v in m.mode.items())))
                       for m in c.mechanisms))
    assert len(seen) == 1
    words = [d for d, _ in seen.pop()]
    assert words == ["node E can move without stretching a rod", "node F can move without stretching a rod"]
