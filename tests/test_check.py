"""The structure check (docs/numerics.md, docs/files.md) against hand counts and known cases."""
import glob
import json
import os
import time

import numpy as np
import pytest

import engine.analysis.check as check
from engine.analysis.check import check_structure
from engine.model.model import build_model
from engine.model.scene import parse_scene
from tests.conftest import SCENES, load


def truss(particles, rods):
    """A model from (id, x, y, support) tuples and 'AB'-style rod names."""
    sc = {"format": "fpm-scene/1", "name": "t",
          "materials": {"s": {"EA": 1e6, "mass_per_length": 1.0}},
          "particles": [{"id": p, "pos": [x, y], "mass": 1.0, **({"support": list(s)} if s else {})}
                        for p, x, y, s in particles],
          "rods": [{"id": r, "nodes": [r[0], r[1]], "material": "s"} for r in rods]}
    return build_model(parse_scene(sc, "t.yaml"))


SQUARE = [("A", 0, 0, "xy"), ("B", 1, 0, "y"), ("C", 1, 1, ""), ("D", 0, 1, "")]


@pytest.fixture(params=["dense", "sparse"])
def path(request, monkeypatch):
    """Every hand case runs both ways: dense eigendecomposition and the sparse inertia count."""
    if request.param == "sparse":
        monkeypatch.setattr(check, "DENSE_DOF", 0)
    return request.param


# (scene, joints, rods, restraints, degree, stable) counted by hand
SHIPPED = {
    "hyperstatic_square.yaml": (4, 6, 3, 1, True),
    "hyperstatic_lesson.yaml": (4, 6, 3, 1, True),
    "pratt_bridge.yaml": (8, 13, 3, 0, True),
    "two_bar.yaml": (3, 2, 4, 0, True),
    "hard/von_mises_arch.yaml": (3, 2, 5, 1, True),
    "newtons_cradle.yaml": (10, 5, 10, -5, False),   # five pendulums
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_scenes(name):
    c = check_structure(build_model(load(name)))
    assert (c.joints, c.rods, c.restraints, c.indeterminacy, c.stable) == SHIPPED[name]
    if name == "newtons_cradle.yaml":
        assert [m.description for m in c.mechanisms] == [
            f"the part S{k}, B{k} is free to rotate about S{k}" for k in range(1, 6)]
        assert len(c.warnings()) == 5


def test_every_shipped_scene_checks_and_collision_scenes_are_quiet():
    for f in glob.glob(os.path.join(SCENES, "**", "*.yaml"), recursive=True):
        m = build_model(load(os.path.relpath(f, SCENES)))
        c = check_structure(m)
        if m.n_rods == 0 and not m.support.any():
            assert c.joints == 0 and c.stable and c.warnings() == []


def test_determinate_truss(path):
    # a triangle on a pin and a roller: m + r − 2j = 3 + 3 − 6 = 0
    c = check_structure(truss([("A", 0, 0, "xy"), ("B", 2, 0, "y"), ("C", 1, 1, "")], ["AB", "BC", "CA"]))
    assert (c.indeterminacy, c.stable, c.mechanisms) == (0, True, [])
    assert c.message == "stable, statically determinate"


def test_hyperstatic_square_message():
    c = check_structure(build_model(load("hyperstatic_square.yaml")))
    assert c.message == "stable, statically indeterminate to degree 1"
    assert c.to_json("Hyperstatic square") == {
        "format": "fpm-check/1", "scene": "Hyperstatic square", "dimension": 2, "joints": 4, "rods": 6,
        "restraints": 3, "indeterminacy": 1, "stable": True, "mechanisms": [],
        "message": "stable, statically indeterminate to degree 1"}


def test_square_without_diagonals_racks(path):
    c = check_structure(truss(SQUARE, ["AB", "BC", "CD", "DA"]))
    assert (c.indeterminacy, c.stable, len(c.mechanisms)) == (-1, False, 1)
    mech = c.mechanisms[0]
    assert mech.kind == "internal" and mech.description == "the panel A-B-C-D can rack"
    # racking: C and D sway together along x, A and B stay
    assert mech.mode == {"C": [1.0, 0.0], "D": [1.0, 0.0]}


def test_pendulum_is_free_to_rotate(path):
    c = check_structure(truss([("A", 0, 0, "xy"), ("B", 1, 0.5, "")], ["AB"]))
    assert (c.indeterminacy, c.count) == (-1, 1)
    m = c.mechanisms[0]
    assert (m.kind, m.description) == ("rigid-body", "free to rotate about A")
    assert m.mode == {"B": [-0.5, 1.0]}          # perpendicular to AB
    assert c.warnings() == ["structure check: free to rotate about A (rigid-body mechanism)"]


def test_no_supports_three_rigid_body_motions(path):
    c = check_structure(truss([("A", 0, 0, ""), ("B", 1, 0, ""), ("C", 0.3, 1, "")], ["AB", "BC", "CA"]))
    assert (c.restraints, c.indeterminacy, c.count) == (0, -3, 3)
    assert [m.description for m in c.mechanisms] == [
        "free to translate along x", "free to translate along y", "free to rotate about A"]
    assert all(m.kind == "rigid-body" for m in c.mechanisms)


def test_roller_alone_slides_and_turns(path):
    c = check_structure(truss([("A", 0, 0, "y"), ("B", 1, 0, ""), ("C", 0.5, 1, "")], ["AB", "BC", "CA"]))
    assert [m.description for m in c.mechanisms] == ["free to translate along x", "free to rotate about A"]


def test_critical_form_three_collinear_joints(path):
    # m + r − 2j = 2 + 4 − 6 = 0, yet B can move perpendicular to the line at first order
    c = check_structure(truss([("A", 0, 0, "xy"), ("B", 1, 0, ""), ("C", 2, 0, "xy")], ["AB", "BC"]))
    assert c.indeterminacy == 0 and not c.stable and c.count == 1
    m = c.mechanisms[0]
    assert (m.kind, m.description, m.mode) == ("internal", "node B can move without stretching a rod",
                                               {"B": [0.0, 1.0]})
    assert "critical form" in c.message


def test_free_discs_are_not_joints():
    m = truss([("A", 0, 0, "xy"), ("B", 2, 0, "y"), ("C", 1, 1, ""), ("E", 5, 5, "")], ["AB", "BC", "CA"])
    c = check_structure(m)
    assert (c.joints, c.stable, c.free_bodies) == (3, True, 1)


def test_fpm_check_command(tmp_path, capsys):
    from tools import cli
    out = tmp_path / "check.json"
    assert cli.main(["check", os.path.join(SCENES, "newtons_cradle.yaml"), "-o", str(out),
                     "--png", str(tmp_path / "m.png")]) == 0
    data = json.loads(out.read_text())
    assert data["format"] == "fpm-check/1" and data["stable"] is False and len(data["mechanisms"]) == 5
    assert (tmp_path / "m.png").stat().st_size > 2000
    assert cli.main(["check", os.path.join(SCENES, "hyperstatic_square.yaml")]) == 0
    assert capsys.readouterr().out.strip() == "stable, statically indeterminate to degree 1"


def test_lattice_1e5_rods_in_seconds():
    """A braced 183 × 183 lattice (100,833 rods, 67,344 free components): the sparse path."""
    from tools.scene_gen import lattice
    L = lattice(183, 183)
    n, R = len(L["particle_pos"]), len(L["rod_nodes"])
    base = truss([("A", 0, 0, "xy"), ("B", 1, 0, "")], ["AB"])
    m = base.with_changes(particle_ids=[f"p{i}" for i in range(n)], rod_ids=[f"r{i}" for i in range(R)],
                          x0=L["particle_pos"], support=L["particle_support"],
                          rod_nodes=L["rod_nodes"].astype(np.int32), rest_length=np.ones(R), EA=np.ones(R))
    t = time.perf_counter()
    c = check_structure(m)
    took = time.perf_counter() - t
    assert R > 1e5 and c.stable and c.indeterminacy == R + 2 * 184 - 2 * n
    # drop the top-right cell's vertical and diagonal: its corner node hangs on one rod
    keep = np.ones(R, bool)
    top = n - 1
    keep[np.flatnonzero((L["rod_nodes"] == top).any(axis=1))[1:]] = False
    c2 = check_structure(m, rods=keep)
    assert not c2.stable and c2.count == 1
    assert c2.mechanisms[0].description == f"node p{top} can move without stretching a rod"
    assert took < 10.0, f"{took:.1f} s"


def test_run_carries_the_check_warnings(tmp_path, capsys):
    """A structure with no supports used to complete silently: now the result and stderr say it."""
    from tools import cli
    scene = tmp_path / "free.yaml"
    scene.write_text("""format: fpm-scene/1
name: No supports
simulation: {dt: auto, duration: 0.001}
materials: {s: {EA: 1.0e6, mass_per_length: 1.0}}
particles:
  - {id: A, pos: [0, 0]}
  - {id: B, pos: [1, 0]}
  - {id: C, pos: [0.5, 1]}
rods:
  - {id: AB, nodes: [A, B], material: s}
  - {id: BC, nodes: [B, C], material: s}
  - {id: CA, nodes: [C, A], material: s}
""")
    out = tmp_path / "r.json"
    assert cli.main(["run", str(scene), "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    want = ["structure check: free to translate along x (rigid-body mechanism)",
            "structure check: free to translate along y (rigid-body mechanism)",
            "structure check: free to rotate about A (rigid-body mechanism)"]
    assert res["warnings"] == want
    err = capsys.readouterr().err
    assert all(f"warning: {w}" in err for w in want)
    assert check.run_warnings(build_model(load("two_bar.yaml"))) == []


def test_run_warnings_on_large_models_only_look_for_rigid_body_motions(monkeypatch):
    monkeypatch.setattr(check, "RUN_CHECK_MAX_DOF", 0)
    m = truss([("A", 0, 0, ""), ("B", 1, 0, ""), ("C", 0.3, 1, "")], ["AB", "BC", "CA"])
    assert len(check.run_warnings(m)) == 3
    m = truss(SQUARE, ["AB", "BC", "CD", "DA"])        # racks: an internal mechanism, not searched
    assert check.run_warnings(m) == []


def test_sparse_direct_stiffness_equals_dense(monkeypatch):
    """statics.solve above DENSE_MAX takes the sparse path: the same answer on the hyperstatic
    square with a pre-strained rod (rest length ≠ initial distance), and the same mechanism error."""
    from engine.analysis import statics
    m = build_model(load("hyperstatic_square.yaml"))
    m = m.with_changes(rest_length=m.rest_length * np.array([1, 1, 1, 1, 0.999, 1]))
    dense = statics.solve(m)
    monkeypatch.setattr(statics, "DENSE_MAX", 0)
    sparse = statics.solve(m)
    for k in ("u", "N", "reaction"):
        assert np.allclose(sparse[k], dense[k], rtol=1e-9, atol=1e-9 * np.abs(dense[k]).max())
    with pytest.raises(statics.Mechanism):
        statics.solve(m, rods=np.array([0, 1, 2, 3]))


def test_3d_tetrahedron(path):
    """dimension 3 (m + r − 3j): a free tetrahedron has six rigid-body motions; pinned at one
    joint it turns about three axes through it; on 3 + 2 + 1 restraints it is determinate."""
    base = truss([("A", 0, 0, ""), ("B", 1, 0, "")], ["AB"])
    x = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    rods = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], np.int32)
    tet = base.with_changes(particle_ids=list("ABCD"), rod_ids=[f"r{k}" for k in range(6)], x0=x,
                            v0=np.zeros((4, 3)), support=np.zeros((4, 3), bool), rod_nodes=rods,
                            rest_length=np.ones(6), EA=np.ones(6), mass=np.ones(4), radius=np.zeros(4))
    c = check_structure(tet)
    assert (c.dimension, c.indeterminacy, c.count) == (3, -6, 6)
    assert [m.description for m in c.mechanisms[:3]] == [f"free to translate along {a}" for a in "xyz"]
    pinned = np.zeros((4, 3), bool)
    pinned[0] = True
    c = check_structure(tet.with_changes(support=pinned))
    assert [m.description for m in c.mechanisms] == [
        f"free to rotate about an axis along {a} through A" for a in "xyz"]
    sup = np.array([[1, 1, 1], [0, 1, 1], [0, 0, 1], [0, 0, 0]], bool)
    c = check_structure(tet.with_changes(support=sup))
    assert (c.indeterminacy, c.stable) == (0, True)


def test_supported_particles_without_rods(path):
    """A pinned particle with no rod is a joint that cannot move; a roller lets its particle
    slide, and nothing turns about a single point."""
    sc = {"format": "fpm-scene/1", "name": "n", "particles": [
        {"id": "A", "pos": [0, 0], "support": ["x", "y"]},
        {"id": "B", "pos": [1, 0], "support": ["y"], "mass": 1.0}]}
    c = check_structure(build_model(parse_scene(sc, "n.yaml")))
    assert (c.joints, c.restraints, c.indeterminacy, c.count) == (2, 3, -1, 1)
    assert [m.description for m in c.mechanisms] == ["node B is free to translate along x"]


def test_mode_figure_font_and_footer(tmp_path):
    # Pillow's default font set "internalmechanism" without its space and lacks the project's
    # glyphs; with DejaVu the message takes three lines and the fixed footer cut the third
    from PIL import Image
    from render.mode_figure import font, mode_figure
    from render.overlay import font_path
    assert font(14).path == font_path()      # the figure's labels: the project's font
    model = truss(SQUARE, ["AB", "BC", "CD", "DA"])
    c = check_structure(model)
    out = tmp_path / "m.png"
    mode_figure(model, c, str(out))
    im = np.asarray(Image.open(out).convert("L"))
    assert (im[-6:] > 250).all(), "the message runs to the bottom edge"
    assert (im[-60:-6] < 128).any()


def test_one_free_particle_in_the_singular():
    sc = {"format": "fpm-scene/1", "name": "ball", "particles": [{"id": "A", "pos": [0, 0], "mass": 1.0}]}
    assert check_structure(build_model(parse_scene(sc, "t.yaml"))).message.endswith("(1 free particle)")
