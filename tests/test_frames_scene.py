"""Frame keys in the scene file (type: beam, EI, release, rz, moment, inertia, plastic_moment):
the arrays they give, and one-line errors naming the place."""
import numpy as np
import pytest
import yaml

from engine.model.model import build_model
from engine.model.scene import SceneError, parse_scene

BASE = """
format: fpm-scene/1
materials:
  steel: {type: beam, EA: 2.0e9, EI: 2.0e6, mass_per_length: 60}
particles:
  - {id: A, pos: [0, 0], support: [x, y, rz]}
  - {id: B, pos: [3, 0]}
  - {id: C, pos: [3, 4], support: fixed}
rods:
  - {id: AB, nodes: [A, B], material: steel, plastic_moment: 5.0e4}
  - {id: BC, nodes: [B, C], material: steel, release: [end]}
loads:
  - {node: B, moment: 1.5e3, ramp: 1.0}
  - {node: B, force: [0, -100]}
"""


def scene(edit=None):
    doc = yaml.safe_load(BASE)
    if edit:
        edit(doc)
    return parse_scene(doc, "frame.yaml")


def test_frame_arrays():
    m = build_model(scene())
    b = m.beams
    assert b.is_beam.tolist() == [True, True]
    assert b.release.tolist() == [[False, False], [False, True]]
    assert b.rz.tolist() == [True, False, True]
    assert m.support.tolist() == [[True, True], [False, False], [True, True]]
    assert b.plastic_moment[0] == 5e4 and np.isinf(b.plastic_moment[1])
    assert b.load_moment.tolist() == [1.5e3, 0.0]
    # J = Σ m_b L0²/24 at each end: AB 60·3 kg over 3 m, BC 60·4 kg over 4 m
    JAB, JBC = 180 * 9 / 24, 240 * 16 / 24
    assert b.inertia == pytest.approx([JAB, JAB + JBC, JBC])
    assert b.rotation_dof(m).tolist() == [True, True, False]   # BC is released at C
    assert b.external_moment(m, 0.5) == pytest.approx([0, 750, 0])
    assert m.euler_load is None or np.isinf(m.euler_load).all()   # beams bend, no axial cap
    assert m.state().rot["theta"].shape == (3,)


def test_particle_inertia_adds_to_the_lumped_one():
    def edit(d):
        d["particles"][1]["inertia"] = 2.0
    assert build_model(scene(edit)).beams.inertia[1] == pytest.approx(180 * 9 / 24 + 240 * 16 / 24 + 2.0)


def test_a_truss_scene_has_no_frame_part():
    def edit(d):
        d["materials"]["steel"].pop("type")
        d["rods"][0].pop("plastic_moment")
        d["rods"][1].pop("release")
        d["loads"] = d["loads"][1:]
        d["particles"][0]["support"] = ["x", "y"]
        d["particles"][2]["support"] = ["x", "y"]
    assert build_model(scene(edit)).beams is None


@pytest.mark.parametrize("edit, place, words", [
    (lambda d: d["materials"]["steel"].pop("EI"), "rods[0].EI", "needs a bending stiffness"),
    (lambda d: d["rods"][1].update(release=["middle"]), "rods[1].release[0]", "not one of"),
    (lambda d: d["rods"][1].update(release=7), "rods[1].release", "released ends"),
    (lambda d: d["materials"]["steel"].update(type="girder"), "materials.steel.type", "not one of"),
    (lambda d: d["materials"]["steel"].update(release=["end"]), "materials.steel.release", "unknown key"),
    (lambda d: d["rods"].append({"id": "T", "nodes": ["A", "C"], "EA": 1e9, "release": ["end"]}),
     "rods[2].release", "not a beam"),
    (lambda d: d["rods"].append({"id": "T", "nodes": ["A", "C"], "EA": 1e9, "plastic_moment": 1.0}),
     "rods[2].plastic_moment", "not a beam"),
    (lambda d: d["rods"][0].update(plastic_moment=-1), "rods[0].plastic_moment", "positive"),
    (lambda d: d["loads"].append({"node": "C", "moment": 5.0}), "loads[2].moment", "acts on nothing"),
    (lambda d: d["loads"].append({"node": "B", "moment": "big"}), "loads[2].moment", "expected a number"),
    (lambda d: d["particles"][1].update(inertia=-1), "particles[1].inertia", "negative"),
    (lambda d: d["materials"]["steel"].pop("mass_per_length") and d["particles"][1].update(mass=5),
     "particles[1]", "no rotational inertia"),
])
def test_bad_frame_keys_name_the_place(edit, place, words):
    with pytest.raises(SceneError) as e:
        scene(edit)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(f"frame.yaml: {place}: "), msg
    assert words in msg


def test_beams_are_planar():
    def edit(d):
        d["dimension"] = 3
        for p in d["particles"]:
            p["pos"] = p["pos"] + [0]
            p["support"] = ["x", "y", "z"]
        d["loads"] = []
    with pytest.raises(SceneError, match=r"^frame.yaml: rods\[0\].type: beams are planar"):
        scene(edit)
    with pytest.raises(SceneError, match=r"particles\[0\].support: 'rz' is a rotational support"):
        scene(lambda d: [d.update(dimension=3)] + [p.update(pos=p["pos"] + [0]) for p in d["particles"]])


def test_cli_exit_2_on_a_bad_frame(tmp_path, capsys):
    from tools.cli import main
    doc = yaml.safe_load(BASE)
    doc["rods"][1]["release"] = ["middle"]
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc))
    assert main(["run", str(p), "-o", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "rods[1].release[0]" in err
    assert not (tmp_path / "r.json").exists()
