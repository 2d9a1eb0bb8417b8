"""Scene validation: the contract's bad scenes, YAML 1.2 numbers, and mutated valid scenes that
must either load or fail with one line (never a traceback)."""
import copy
import glob
import os

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.model.model import build_model
from engine.run.runner import settings_for
from engine.model.scene import SceneError, load_scene, parse_scene
from tests.conftest import SCENES, SHARED
from tools import cli

BAD = {"unknown_node.yaml": "'E'", "zero_length.yaml": "AB", "negative_stiffness.yaml": "EA",
       "not_a_number.yaml": "pos", "unknown_key.yaml": "suport", "duplicate_id.yaml": "duplicate",
       "not_yaml.yaml": "line", "binary.yaml": "binary.yaml"}


@pytest.mark.parametrize("name", sorted(BAD))
def test_contract_bad_scenes(tmp_path, capsys, name):
    path = os.path.join(SHARED, "contract", "bad", name)
    if not os.path.exists(path):
        pytest.skip("../shared/contract is not beside the project")
    out = tmp_path / "r.json"
    assert cli.main(["run", path, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert name in err and BAD[name] in err
    assert not out.exists()


def test_messages_name_the_place():
    doc = yaml.safe_load(open(os.path.join(SCENES, "hyperstatic_square.yaml")))
    d = copy.deepcopy(doc)
    d["rods"][3]["nodes"][1] = "E"
    with pytest.raises(SceneError, match=r"rods\[3\]\.nodes\[1\]: unknown particle 'E'"):
        parse_scene(d, "x.yaml")
    d = copy.deepcopy(doc)
    d["materials"]["steel"]["EA"] = "stiff"
    with pytest.raises(SceneError, match=r"materials\.steel\.EA: expected a number"):
        parse_scene(d, "x.yaml")
    d = copy.deepcopy(doc)
    d["particles"][0]["support"] = "pinned"          # (the words it takes: pin, fixed, none)
    with pytest.raises(SceneError, match=r"particles\[0\]\.support: expected 'pin' .*'fixed'.* got 'pinned'"):
        parse_scene(d, "x.yaml")


def test_yaml12_exponent_numbers():
    """PyYAML reads 2.0e8 and 1e5 as strings; the loader reads them as numbers (YAML 1.2)."""
    text = """format: fpm-scene/1
particles:
  - {id: A, pos: [0, 0], support: [x, y]}
  - {id: B, pos: [1e0, 0], mass: 1e-3}
rods:
  - {id: AB, nodes: [A, B], EA: 2.0e8, damping: 1E2}
loads:
  - {node: B, force: [-5e+3, 0]}
"""
    sc = load_scene("t.yaml", text=text)
    assert sc.rod_EA[0] == 2.0e8 and sc.rod_damping[0] == 100.0
    assert sc.particle_pos[1, 0] == 1.0 and sc.particle_mass[1] == 1e-3
    assert sc.loads[0]["force"] == (-5e3, 0.0)


def test_mass_lumping_and_rest_length_default():
    sc = load_scene(os.path.join(SCENES, "hyperstatic_square.yaml"))
    m = build_model(sc)
    L = np.array([1.5, 1.5, 1.5, 1.5, 1.5 * np.sqrt(2), 1.5 * np.sqrt(2)])
    assert m.rest_length == pytest.approx(L, rel=1e-12)
    # each corner: half of two sides and one diagonal, 6.15 kg/m
    assert m.mass == pytest.approx([0.5 * 6.15 * (3.0 + L[4])] * 4, rel=1e-12)


def test_arrays_npz(tmp_path):
    np.savez(tmp_path / "m.npz", particle_pos=np.array([[0, 0], [1, 0], [1, 1.0]]),
             particle_support=np.array([[1, 1], [0, 1], [0, 0]], bool), rod_nodes=np.array([[0, 1], [1, 2], [0, 2]]),
             rod_material=np.array([0, 0, 1]))
    text = """format: fpm-scene/1
arrays: m.npz
materials: {a: {EA: 1.0e6, mass_per_length: 1.0}, b: {EA: 2.0e6, mass_per_length: 1.0}}
particles: [{id: extra, pos: [2, 2], mass: 1}]
rods: [{id: tie, nodes: [p2, extra], EA: 5.0e5}]
loads: [{node: p2, force: [10, 0]}]
"""
    (tmp_path / "s.yaml").write_text(text)
    sc = load_scene(str(tmp_path / "s.yaml"))
    assert sc.particle_ids == ["p0", "p1", "p2", "extra"] and sc.rod_ids == ["r0", "r1", "r2", "tie"]
    assert list(sc.rod_EA) == [1e6, 1e6, 2e6, 5e5]
    assert sc.loads[0]["node"] == 2


VALID = sorted(glob.glob(os.path.join(SCENES, "*.yaml")))
JUNK = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True, allow_infinity=True),
                 st.text(max_size=6), st.lists(st.integers(-2, 2), max_size=3),
                 st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
                 st.sampled_from(["A", "B", "C", "x", "y", "1e5", "auto", "equilibrium", "steel"]))


def paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:6]):
            yield from paths(v, prefix + (i,))


@st.composite
def mutated(draw):
    path = draw(st.sampled_from([p for p in VALID if "disc_box" not in p]))
    doc = yaml.safe_load(open(path))
    for _ in range(draw(st.integers(1, 3))):
        ps = [p for p in paths(doc) if p]
        target = draw(st.sampled_from(ps))
        parent = doc
        for k in target[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        key = target[-1]
        if action == "replace":
            parent[key] = draw(JUNK)
        elif action == "delete":
            del parent[key]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(["extra", "EA", "mass", "support", "ramp", "radius"]))] = draw(JUNK)
        else:
            parent.append(draw(JUNK))
        if not isinstance(doc, dict):
            break
    return path, doc


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_scenes_load_or_fail_with_one_line(case):
    path, doc = case
    try:
        sc = parse_scene(doc, path)
        m = build_model(sc)
        settings_for(sc, m)
    except SceneError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith(os.path.basename(path) + ":")
