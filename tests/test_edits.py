"""The window's edits as Model → Model functions (engine/model/edits.py), without Taichi: each
edit gives the model the loader gives for the scene with that edit (the one builder,
engine/model/builder.py), leaves the model it was given as it was (undo keeps that one), and
keeps the masses lumped as the loader lumps them."""
import copy
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from engine.model import edits
from engine.model.edits import EditError
from engine.model.model import Model, build_model
from engine.model.scene import parse_scene
from tests.conftest import ROOT, SCENES


def scene_doc(name):
    with open(os.path.join(SCENES, name)) as f:
        return yaml.safe_load(f)


def model_of(doc):
    return build_model(parse_scene(copy.deepcopy(doc), "edited.yaml"))


def differences(a, b, where="model"):
    """Where two models differ: every field, arrays by dtype, shape and bytes (beams included)."""
    if dataclasses.is_dataclass(a):
        if type(a) is not type(b):
            return [f"{where}: {type(a).__name__} vs {type(b).__name__}"]
        return [d for f in dataclasses.fields(a) for d in differences(getattr(a, f.name), getattr(b, f.name),
                                                                       f"{where}.{f.name}")]
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        same = (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and a.shape == b.shape and a.tobytes() == b.tobytes())
        return [] if same else [f"{where}: {a!r} vs {b!r}"]
    return [] if type(a) is type(b) and a == b else [f"{where}: {a!r} vs {b!r}"]


def snapshot(model):
    return copy.deepcopy(model)


def busy_doc():
    """The Pratt crossing (a moving load) with a scheduled and a ramped nodal load, a cable, a rod
    with EI and a compression limit, and a member-loss event: every table the builder lays out."""
    d = scene_doc("pratt_crossing.yaml")
    del d["history"]                                  # its probes name rods the edits delete
    d["loads"] += [{"node": "L1", "force": [0.0, -5.0e4], "schedule": [[0.0, 0.0], [1.0, 1.0], [2.0, 0.5]]},
                   {"node": "U2", "force": [1.0e4, 0.0], "ramp": 1.0},
                   {"node": "L3", "force": [0.0, -2.0e4], "schedule": [[0.0, 1.0], [4.0, 0.0]]}]
    d["loads"][0]["schedule"] = [[0.0, 1.0], [3.0, 0.5]]
    d["rods"] += [{"id": "CAB", "nodes": ["L0", "U2"], "EA": 1.0e7, "mass": 20.0, "tension_only": True}]
    d["rods"][4].update(EI=2.0e6, yield_compression=3.0e6)        # U1U2: buckles before it yields
    d["events"] = [{"time": 3.0, "remove": "U3L2"}]
    return d


def index(model, pid):
    return model.particle_ids.index(pid)


def assert_same(a, b):
    diff = differences(a, b)
    assert diff == [], "\n".join(diff[:5])


def assert_lumped(m):
    """Own mass + half of each rod at its ends (summed here rod by rod, independently)."""
    expect = m.own_mass.astype(float).copy()
    for (a, b), mr in zip(m.rod_nodes, m.rod_mass):
        expect[a] += 0.5 * mr
        expect[b] += 0.5 * mr
    assert m.mass == pytest.approx(expect, rel=1e-15, abs=0)


# -- the builder ----------------------------------------------------------------------------
def test_the_comparison_can_fail():
    m = model_of(busy_doc())
    assert differences(m, m.with_changes(mass=np.nextafter(m.mass, np.inf))) != []
    assert differences(m, m.with_changes(load_node=m.load_node.astype(np.int64))) != []
    assert differences(m, m.with_changes(tension_only=None)) != []


@pytest.mark.parametrize("name", ["hyperstatic_square.yaml", "guyed_mast.yaml", "pratt_crossing.yaml",
                                  "portal_frame.yaml", "tripod.yaml", "buckling_lesson.yaml"])
def test_a_model_is_its_tables(name):
    m = model_of(scene_doc(name))
    assert_same(Model.from_tables(m.tables()), m)


def test_the_busy_scene_has_every_table():
    m = model_of(busy_doc())
    assert m.n_moving == 1 and m.n_loads == 3 and len(m.sched_t) == 2 + 3 + 2
    assert m.cables.sum() == 1 and m.events and m.buckling_governs.any()
    assert_same(Model.from_tables(m.tables()), m)


# -- each edit is the loader's model of the edited scene ------------------------------------------
def test_add_particle_and_rod_as_the_scene_gives_them():
    d = busy_doc()
    m = model_of(d)
    m1 = edits.add_particle(m, [6.0, -2.0], mass=3.5)
    d1 = copy.deepcopy(d)
    d1["particles"].append({"id": "N9", "pos": [6.0, -2.0], "mass": 3.5})
    assert_same(m1, model_of(d1))
    m2 = edits.add_rod(m1, index(m1, "N9"), index(m1, "L2"), yield_tension=4.0e5)
    r = m2.n_rods - 1
    d1["rods"].append({"id": m2.rod_ids[r], "nodes": ["N9", "L2"], "EA": float(m2.EA[r]),
                       "mass": float(m2.rod_mass[r]), "damping": float(m2.damping[r]), "yield_tension": 4.0e5})
    assert_same(m2, model_of(d1))        # rest length by the loader's rule, masses lumped again
    assert m2.EA[r] == np.median(m.EA) and m2.damping[r] == np.median(m1.damping)


def test_add_rod_in_3d_and_a_first_rod():
    d = scene_doc("tripod.yaml")
    m = model_of(d)
    a, b = next((a, b) for a in range(m.n_particles) for b in range(a + 1, m.n_particles)
                if edits.rod_between(m, a, b) is None)
    m2 = edits.add_rod(m, a, b, EA=3.0e8)
    d["rods"].append({"id": m2.rod_ids[-1], "nodes": [m.particle_ids[a], m.particle_ids[b]], "EA": 3.0e8,
                      "mass": float(m2.rod_mass[-1]), "damping": float(m2.damping[-1])})
    assert_same(m2, model_of(d))
    lone = model_of({"format": "fpm-scene/1", "particles": [{"id": "P", "pos": [0, 0], "mass": 1.0},
                                                           {"id": "Q", "pos": [1, 0], "mass": 1.0}]})
    first = edits.add_rod(lone, 0, 1)
    assert first.EA[0] == 1e7 and first.damping[0] > 0 and first.rod_mass[0] == 0


@pytest.mark.parametrize("rod", ["L1L2", "U3L2", "CAB", "U1U2"])
def test_delete_rod_as_the_scene_without_it(rod):
    """With its event (U3L2), the only cable (CAB: no cable table left) or its Euler load (U1U2)."""
    d = busy_doc()
    m = model_of(d)
    out = edits.delete_rod(m, m.rod_ids.index(rod))
    d["rods"] = [r for r in d["rods"] if r["id"] != rod]
    d["events"] = [e for e in d["events"] if e["remove"] != rod]
    assert_same(out, model_of(d))
    assert_lumped(out)
    assert (out.tension_only is None) == (rod == "CAB")


@pytest.mark.parametrize("pid", ["L1", "L3", "U2", "U1"])
def test_delete_particle_as_the_scene_without_it(pid):
    """Its rods, loads (their schedule rows) and any moving load whose path crosses it go too; the
    others' indices are renumbered."""
    d = busy_doc()
    m = model_of(d)
    out = edits.delete_particle(m, index(m, pid))
    d["particles"] = [p for p in d["particles"] if p["id"] != pid]
    gone = {r["id"] for r in d["rods"] if pid in r["nodes"]}
    d["rods"] = [r for r in d["rods"] if r["id"] not in gone]
    d["events"] = [e for e in d["events"] if e["remove"] not in gone]
    d["loads"] = [ld for ld in d["loads"] if ld.get("node") != pid and pid not in ld.get("moving", {}).get("path", [])]
    assert_same(out, model_of(d))
    assert_lumped(out)
    assert out.n_moving == (0 if pid in ("L1", "L3") else 1)


def test_add_and_remove_loads_as_the_scene_gives_them():
    d = busy_doc()
    m = model_of(d)
    out = edits.add_load(m, index(m, "U3"), [2.0e3, -7.0e3])
    d1 = copy.deepcopy(d)
    d1["loads"].append({"node": "U3", "force": [2.0e3, -7.0e3]})
    assert_same(out, model_of(d1))
    for k in range(m.n_loads):                       # each fixed load (the moving one is loads[0])
        d2 = copy.deepcopy(d)
        del d2["loads"][1 + k]
        assert_same(edits.remove_load(m, k), model_of(d2))
    d3 = copy.deepcopy(d)
    d3["loads"][1]["force"], d3["loads"][3]["force"] = [0.0, -9.0e4], [0.0, 0.0]
    F = m.load_force.copy()
    F[0], F[2] = [0.0, -9.0e4], [0.0, 0.0]
    assert_same(edits.set_load_forces(m, F), model_of(d3))


def test_add_a_moving_load_as_the_scene_gives_it():
    d = busy_doc()
    m = model_of(d)
    path = [index(m, p) for p in ("U1", "U2", "U3")]
    out = edits.add_moving_load(m, path, [0.0, -3.0e4], 2.0, start=1.25)
    d["loads"].append({"moving": {"path": ["U1", "U2", "U3"], "speed": 2.0, "start": 1.25}, "force": [0.0, -3.0e4]})
    assert_same(out, model_of(d))
    with pytest.raises(EditError, match="zero length"):
        edits.add_moving_load(m, [path[0], path[0]], [0.0, -1.0], 1.0)
    with pytest.raises(EditError, match="speed"):
        edits.add_moving_load(m, path, [0.0, -1.0], 0.0)


@pytest.mark.parametrize("key,value", [("EA", 3.0e9), ("damping", 0.0), ("yield_tension", 5.0e5),
                                       ("yield_compression", 9.0e6), ("yield_compression", 1.0e5)])
def test_set_rod_as_the_scene_gives_it(key, value):
    """On U1U2 (with EI): a compression limit above its Euler load stays capped there."""
    d = busy_doc()
    m = model_of(d)
    out = edits.set_rod(m, m.rod_ids.index("U1U2"), key, value)
    d["rods"][4][key] = value
    assert_same(out, model_of(d))
    if key == "yield_compression":
        r = m.rod_ids.index("U1U2")
        assert out.yield_compression[r] == min(value, m.euler_load[r])


@pytest.mark.parametrize("key,value,entry", [("mass", 40.0, {"mass": 40.0}), ("radius", 0.3, {"radius": 0.3}),
                                             ("support_x", True, {"support": ["x"]})])
def test_set_particle_as_the_scene_gives_it(key, value, entry):
    d = busy_doc()
    m = model_of(d)
    out = edits.set_particle(m, index(m, "U2"), key, value)
    d["particles"][6].update(entry)
    assert_same(out, model_of(d))
    assert_lumped(out)
    sup = edits.set_support(m, index(m, "L2"), [True, True])
    d2 = busy_doc()
    d2["particles"][2]["support"] = ["x", "y"]
    assert_same(sup, model_of(d2))


def test_an_edit_on_a_frame_keeps_its_beam_tables():
    d = scene_doc("portal_frame.yaml")
    m = model_of(d)
    r = m.n_rods - 1
    out = edits.delete_rod(m, r)
    d["rods"] = [x for x in d["rods"] if x["id"] != m.rod_ids[r]]
    assert_same(out, model_of(d))


# -- frames: beams built by edits ------------------------------------------------------------------
IPE300 = {"EA": 1.13e9, "EI": 1.756e7, "mass_per_length": 42.2, "damping": 2.0e5}


def cantilever_doc():
    """A 3 m cantilever of one beam: A clamped (x, y, rz), B free, 10 kN down at B."""
    return {"format": "fpm-scene/1", "name": "cantilever",
            "particles": [{"id": "A", "pos": [0.0, 0.0], "mass": 1.0, "support": "fixed"},
                          {"id": "B", "pos": [3.0, 0.0], "mass": 2.0}],
            "rods": [{"id": "AB", "nodes": ["A", "B"], "type": "beam", **IPE300}],
            "loads": [{"node": "B", "force": [0.0, -1.0e4]}]}


def empty_model():
    return model_of({"format": "fpm-scene/1", "name": "cantilever"})


@pytest.mark.parametrize("rz_first", [True, False])
def test_a_cantilever_built_by_edits_is_the_loaders(rz_first):
    """Clamped first (a frame without beams gains one) or beam first (a truss becomes a frame,
    then A is clamped): either way every array of the loader's model, Beams included."""
    m = edits.add_particle(empty_model(), [0.0, 0.0], mass=1.0, pid="A")
    m = edits.add_particle(m, [3.0, 0.0], mass=2.0, pid="B")
    clamp = lambda m: edits.set_support(m, 0, [True, True, True])
    if rz_first:
        m = clamp(m)
        assert m.beams is not None and not m.beams.is_beam.size
    m = edits.add_rod(m, 0, 1, rid="AB", kind="beam", EA=IPE300["EA"], EI=IPE300["EI"],
                      mass_per_length=IPE300["mass_per_length"], damping=IPE300["damping"])
    if not rz_first:
        m = clamp(m)
    m = edits.add_load(m, 1, [0.0, -1.0e4])
    want = model_of(cantilever_doc())
    assert want.beams is not None and want.beams.inertia[1] > 0
    assert_same(m, want)
    assert m.beams.inertia == pytest.approx([42.2 * 3.0 ** 3 / 24] * 2, rel=1e-15)   # m_b·L0²/24 each end


def test_a_beam_with_its_release_and_plastic_moment_as_the_scene_gives_it():
    d = scene_doc("portal_frame.yaml")
    m = model_of(d)
    out = edits.add_rod(m, index(m, "A"), index(m, "M"), rid="AM", kind="beam", EI=5.0e6,
                        release=["end"], plastic_moment=1.5e5, yield_tension=9.0e5)
    r = out.n_rods - 1
    d["rods"].append({"id": "AM", "nodes": ["A", "M"], "type": "beam", "EA": float(out.EA[r]), "EI": 5.0e6,
                      "mass": float(out.rod_mass[r]), "damping": float(out.damping[r]), "release": ["end"],
                      "plastic_moment": 1.5e5, "yield_tension": 9.0e5})
    assert_same(out, model_of(d))
    beams = m.beams.is_beam        # copied from the beams: their median EA, mass per length, damping
    assert out.EA[r] == np.median(m.EA) and out.rod_mass[r] / out.rest_length[r] == pytest.approx(
        np.median(m.rod_mass[beams] / m.rest_length[beams]), rel=1e-15)
    assert edits.add_rod(m, index(m, "A"), index(m, "M"), kind="beam").beams.EI[-1] == np.median(m.beams.EI)


def test_a_truss_that_gains_a_beam_becomes_a_frame():
    """As a scene with that one beam: Beams appears, the other rods bars (EI 0), rotational
    inertia lumped at the beam's ends only; its defaults: EI = EA·(L0/20)², the rods' mass per
    length; deleting the beam gives the truss back."""
    d = busy_doc()
    m = model_of(d)
    assert m.beams is None
    a, b = index(m, "L0"), index(m, "U3")
    out = edits.add_rod(m, a, b, kind="beam")
    r = out.n_rods - 1
    L0 = float(np.hypot(*(m.x0[b] - m.x0[a])))
    assert out.beams is not None and list(np.flatnonzero(out.beams.is_beam)) == [r]
    assert out.beams.EI[r] == pytest.approx(out.EA[r] * (L0 / edits.SLENDERNESS) ** 2, rel=1e-15)
    d["rods"].append({"id": out.rod_ids[r], "nodes": ["L0", "U3"], "type": "beam", "EA": float(out.EA[r]),
                      "EI": float(out.beams.EI[r]), "mass": float(out.rod_mass[r]), "damping": float(out.damping[r])})
    assert_same(out, model_of(d))
    J = np.zeros(m.n_particles)
    J[[a, b]] = out.rod_mass[r] * L0 ** 2 / 24
    assert out.beams.inertia == pytest.approx(J, rel=1e-15, abs=0)
    assert_same(edits.delete_rod(out, r), m)


def test_a_first_beam_without_mass_to_copy_is_steel():
    """Massless bars: the beam's mass per length is (ρ/E)·EA, so its turning ends have inertia."""
    lone = model_of({"format": "fpm-scene/1", "particles": [
        {"id": "P", "pos": [0, 0], "mass": 1.0, "support": ["x", "y"]}, {"id": "Q", "pos": [1, 0], "mass": 1.0},
        {"id": "S", "pos": [1, 1], "mass": 1.0}]})
    bar = edits.add_rod(lone, 0, 1)
    assert bar.rod_mass[0] == 0 and bar.beams is None
    out = edits.add_rod(bar, 1, 2, kind="beam", EA=2.1e8)
    assert out.rod_mass[1] == pytest.approx(7850.0 * 2.1e8 / 2.1e11, rel=1e-12)   # ρA, A = EA/E, 1 m
    assert (out.beams.inertia[[1, 2]] > 0).all()
    with pytest.raises(EditError, match="'Q' turns with its beams but has no rotational inertia"):
        edits.add_rod(bar, 1, 2, kind="beam", mass_per_length=0.0)


@pytest.mark.parametrize("pid", ["M", "B", "A"])
def test_delete_a_particle_on_a_frame_as_the_scene_without_it(pid):
    """Its beams and loads go; rz, inertia and the moment load's rows are renumbered."""
    d = scene_doc("portal_frame.yaml")
    d["loads"].append({"node": "C", "moment": 3.0e3})
    d["particles"][3]["inertia"] = 2.5
    m = model_of(d)
    out = edits.delete_particle(m, index(m, pid))
    gone = {r["id"] for r in d["rods"] if pid in r["nodes"]}
    d["particles"] = [p for p in d["particles"] if p["id"] != pid]
    d["rods"] = [r for r in d["rods"] if r["id"] not in gone]
    d["loads"] = [ld for ld in d["loads"] if ld["node"] != pid]
    assert_same(out, model_of(d))
    assert_lumped(out)
    b = out.beams
    assert len(b.rz) == out.n_particles and len(b.is_beam) == out.n_rods and len(b.load_moment) == out.n_loads


@pytest.mark.parametrize("rod", ["AB", "BM", "DC"])
def test_delete_a_beam_as_the_scene_without_it(rod):
    d = scene_doc("portal_frame.yaml")
    d["rods"][1]["release"] = ["end"]
    m = model_of(d)
    out = edits.delete_rod(m, m.rod_ids.index(rod))
    d["rods"] = [r for r in d["rods"] if r["id"] != rod]
    assert_same(out, model_of(d))
    assert len(out.beams.release) == out.n_rods == 3


def test_frame_edits_the_loader_would_refuse_are_refused():
    """A moment left acting on nothing, a turning end left without inertia: one line, nothing
    changed (the loader's own rule, engine/model/beams.py `frame_problems`)."""
    d = cantilever_doc()
    d["loads"].append({"node": "B", "moment": 1.0e3})
    m = model_of(d)
    before = snapshot(m)
    with pytest.raises(EditError, match=r"^deleting 'AB': particle 'B' has no beam end .* acts on nothing"):
        edits.delete_rod(m, 0)
    with pytest.raises(EditError, match="a beam's: add the rod as a beam"):
        edits.add_rod(m, 0, edits.add_particle(m, [0, 3]).n_particles - 1, EI=1.0)
    with pytest.raises(EditError, match="a bar or a beam"):
        edits.add_rod(edits.add_particle(m, [0, 3]), 0, 2, kind="column")
    with pytest.raises(EditError, match="EI: must be positive"):
        edits.add_rod(edits.add_particle(m, [0, 3]), 0, 2, kind="beam", EI=-1.0)
    with pytest.raises(EditError, match="released ends"):
        edits.add_rod(edits.add_particle(m, [0, 3]), 0, 2, kind="beam", release=["middle"])
    assert_same(m, before)


# -- undo: an edit leaves the model it was given as it was -----------------------------------------
EDITS = [
    lambda m: edits.add_particle(m, [1.0, 9.0]),
    lambda m: edits.add_rod(m, 1, 7),
    lambda m: edits.delete_rod(m, 3),
    lambda m: edits.delete_particle(m, 2),
    lambda m: edits.add_load(m, 5, [0.0, -1.0]),
    lambda m: edits.remove_load(m, 0),
    lambda m: edits.set_rod(m, 4, "yield_compression", 1.0),
    lambda m: edits.set_particle(m, 5, "mass", 7.0),
    lambda m: edits.set_support(m, 5, [True, False]),
    lambda m: edits.set_load_forces(m, np.zeros((m.n_loads, 2))),
    lambda m: edits.add_moving_load(m, [5, 6, 7], [0.0, -1.0], 1.0),
    lambda m: edits.add_rod(m, 1, 7, kind="beam"),
    lambda m: edits.set_support(m, 5, [True, False, True]),
]


@pytest.mark.parametrize("k", range(len(EDITS)))
def test_an_edit_leaves_its_model_as_it_was(k):
    m = model_of(busy_doc())
    before = snapshot(m)
    out = EDITS[k](m)
    assert differences(out, m) != []
    assert_same(m, before)
    assert_lumped(out)


def test_the_inverse_edit_gives_the_model_back():
    m = model_of(busy_doc())
    assert_same(edits.delete_particle(edits.add_particle(m, [3.0, 3.0]), m.n_particles), m)
    assert_same(edits.delete_rod(edits.add_rod(m, 1, 7), m.n_rods), m)
    assert_same(edits.remove_load(edits.add_load(m, 5, [1.0, 2.0]), m.n_loads), m)


def test_refused_edits():
    m = model_of(busy_doc())
    with pytest.raises(EditError, match="already joins"):
        edits.add_rod(m, 0, 1)
    with pytest.raises(EditError, match="two different particles"):
        edits.add_rod(m, 2, 2)
    with pytest.raises(EditError, match=r"^rod L0L1: EA: must be positive"):
        edits.set_rod(m, 0, "EA", -1.0)
    with pytest.raises(EditError, match="unknown rod property"):
        edits.set_rod(m, 0, "colour", 1.0)
    free = edits.set_particle(m, index(m, "U2"), "mass", 0.0)      # its rods still give it mass
    assert free.mass[index(m, "U2")] > 0
    lone = edits.add_particle(m, [30.0, 0.0])
    with pytest.raises(EditError, match="no mass"):
        edits.set_particle(lone, lone.n_particles - 1, "mass", 0.0)


def test_the_edits_need_no_taichi():
    """The builder, the loader and the edits run in a process that never imports Taichi."""
    code = ("import sys; from engine.model import edits; from engine.model.model import build_model; "
            "from engine.model.scene import load_scene; "
            "m = build_model(load_scene('scenes/hyperstatic_square.yaml')); "
            "m = edits.delete_rod(edits.add_rod(edits.add_particle(m, [3, 1]), 2, 4), 0); "
            "assert 'taichi' not in sys.modules, 'taichi imported'; print(m.n_rods)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["6"]
