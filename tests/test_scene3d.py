"""`dimension: 3` scenes (docs/numerics.md, docs/scene-format.md): three-number vectors, supports on x, y, z, the 3D wall box,
(N, 3) arrays, and one-line errors when a vector has the other dimension's width."""
import copy

import numpy as np
import pytest

from engine.model.model import build_model
from engine.model.scene import SceneError, load_scene, parse_scene
from tools import cli

TRIPOD = {"format": "fpm-scene/1", "name": "Tripod", "dimension": 3, "gravity": [0, 0, -9.81],
          "materials": {"steel": {"EA": 2.0e8, "mass_per_length": 5.0}},
          "particles": [{"id": "A", "pos": [1, 0, 0], "support": "pin"},
                        {"id": "B", "pos": [-0.5, 0.866, 0], "support": ["x", "y", "z"]},
                        {"id": "C", "pos": [-0.5, -0.866, 0], "support": ["z", "x", "y"]},
                        {"id": "D", "pos": [0.1, 0.05, 2.0], "vel": [0, 0, 1], "mass": 10,
                         "support": ["z"]}],
          "rods": [{"id": "AD", "nodes": ["A", "D"], "material": "steel"},
                   {"id": "BD", "nodes": ["B", "D"], "material": "steel"},
                   {"id": "CD", "nodes": ["C", "D"], "material": "steel"}],
          "loads": [{"node": "D", "force": [1000, 0, -5000]},
                    {"moving": {"path": ["A", "D"], "speed": 1.0}, "force": [0, 0, -10]}],
          "walls": {"box": [-3, -3, -1, 3, 3, 4]},
          "view": {"camera": {"azimuth": 30, "elevation": 25, "orbit": 90}}}


def error(doc):
    with pytest.raises(SceneError) as e:
        parse_scene(doc, "s.yaml")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("s.yaml: ")
    return msg


def test_3d_scene_gives_dim_wide_arrays():
    m = build_model(parse_scene(copy.deepcopy(TRIPOD), "s.yaml"))
    assert m.dim == 3
    for a in (m.x0, m.v0, m.support):
        assert a.shape == (4, 3)
    assert m.load_force.shape == (1, 3) and m.move_force.shape == (1, 3) and m.gravity.shape == (3,)
    assert m.support[:3].all() and m.support[3].tolist() == [False, False, True]
    assert m.state().v[3].tolist() == [0, 0, 0]           # the supported z component starts at rest
    assert m.walls["box"] == (-3, -3, -1, 3, 3, 4)
    L = np.linalg.norm(m.x0[3] - m.x0[0])
    assert m.rest_length[0] == pytest.approx(L, rel=1e-15)
    F = m.external_force(0.0)
    assert F.shape == (4, 3) and F[3, 0] == 1000.0
    assert F[3, 2] == pytest.approx(-5000 + m.mass[3] * -9.81, rel=1e-14)
    sc = parse_scene(copy.deepcopy(TRIPOD), "s.yaml")
    assert sc.view["camera"] == {"azimuth": 30.0, "elevation": 25.0, "distance": None, "orbit": 90.0}


def test_2d_is_the_default():
    doc = {"format": "fpm-scene/1", "particles": [{"id": "A", "pos": [0, 0], "mass": 1}]}
    m = build_model(parse_scene(doc, "s.yaml"))
    assert m.dim == 2 and m.x0.shape == (1, 2) and m.gravity.shape == (2,)


@pytest.mark.parametrize("change, place, words", [
    (lambda d: d["particles"][3].update(pos=[0.1, 2.0]), "particles[3].pos", "three numbers"),
    (lambda d: d["particles"][3].update(vel=[0.0, 1.0]), "particles[3].vel", "three numbers"),
    (lambda d: d["loads"][0].update(force=[0, -5000]), "loads[0].force", "three numbers"),
    (lambda d: d["loads"][1].update(force=[0, -5000]), "loads[1].force", "three numbers"),
    (lambda d: d.update(gravity=[0, -9.81]), "gravity", "three numbers"),
    (lambda d: d["walls"].update(box=[-3, -3, 3, 3]), "walls.box", "[xmin, ymin, zmin, xmax, ymax, zmax]"),
    (lambda d: d["walls"].update(box=[-3, -3, 5, 3, 3, 4]), "walls.box", "zmax > zmin"),
    (lambda d: d["particles"][0].update(support=["w"]), "particles[0].support[0]", "x, y, z"),
    (lambda d: d.update(dimension=4), "dimension", "expected 2 or 3"),
    (lambda d: d["view"].update(camera={"elevation": 95}), "view.camera.elevation", "between"),
])
def test_3d_errors_name_the_place(change, place, words):
    d = copy.deepcopy(TRIPOD)
    change(d)
    msg = error(d)
    assert f"s.yaml: {place}: " in msg and words in msg


@pytest.mark.parametrize("change, place", [
    (lambda d: d["particles"][0].update(pos=[0, 0, 0]), "particles[0].pos"),
    (lambda d: d["loads"][0].update(force=[0, 0, -1]), "loads[0].force"),
    (lambda d: d.update(gravity=[0, 0, -9.81]), "gravity"),
    (lambda d: d.update(walls={"box": [-1, -1, -1, 1, 1, 1]}), "walls.box"),
    (lambda d: d["particles"][0].update(support=["x", "z"]), "particles[0].support[1]"),
    (lambda d: d.update(view={"camera": "fit"}), "view.camera"),
])
def test_2d_scene_with_3d_vectors_says_dimension_3(change, place):
    d = {"format": "fpm-scene/1", "particles": [{"id": "A", "pos": [0, 0], "mass": 1},
                                                 {"id": "B", "pos": [1, 0], "mass": 1}],
         "loads": [{"node": "B", "force": [0, -1]}]}
    change(d)
    msg = error(d)
    assert f"s.yaml: {place}: " in msg and "dimension: 3" in msg


def test_arrays_take_n_by_3_positions(tmp_path):
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    np.savez(tmp_path / "m.npz", particle_pos=pos, particle_support=np.array([[1, 1, 1]] * 3 + [[0, 0, 0]], bool),
             rod_nodes=np.array([[0, 3], [1, 3], [2, 3]]))
    text = "format: fpm-scene/1\ndimension: 3\narrays: m.npz\nmaterials: {a: {EA: 1.0e6, mass_per_length: 1.0}}\n"
    (tmp_path / "s.yaml").write_text(text)
    m = build_model(load_scene(str(tmp_path / "s.yaml")))
    assert m.x0.shape == (4, 3) and m.support[:3].all() and not m.support[3].any()
    assert m.rest_length.tolist() == [1.0, np.sqrt(2), np.sqrt(2)]
    (tmp_path / "s.yaml").write_text(text.replace("dimension: 3\n", ""))
    with pytest.raises(SceneError, match=r"arrays\.particle_pos: expected shape \(N, 2\).*dimension: 3"):
        load_scene(str(tmp_path / "s.yaml"))


def test_fpm_run_takes_a_3d_scene(tmp_path):
    """The engine steps 3D scenes (the plan's dim): every vector of the result has x, y, z."""
    import json
    import yaml
    doc = copy.deepcopy(TRIPOD)
    doc["simulation"] = {"duration": 0.01}
    p = tmp_path / "tripod.yaml"
    p.write_text(yaml.safe_dump(doc))
    out = tmp_path / "r.json"
    assert cli.main(["run", str(p), "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["status"] == "completed"
    for rec in res["particles"].values():
        assert all(len(rec[k]) == 3 for k in ("pos", "vel", "displacement", "reaction"))
