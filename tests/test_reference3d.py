"""The NumPy reference step (engine/core/reference.py) in 3D: the oracle the Taichi engine's 3D step is
checked against. A planar truss run in a vertical plane of space follows its 2D run; an oblique
rod–mass oscillator follows the closed form; the tripod relaxes to the direct-stiffness answer."""
import copy

import numpy as np
import pytest
import yaml

from engine.core import reference
from engine.run import stability
from engine.analysis import statics
from engine.model.effects import infer_effects
from engine.model.model import build_model
from engine.model.scene import parse_scene
from tests.conftest import scene_path


def in_vertical_plane(doc2):
    """(x, y) → (x, 0, y), y restrained everywhere (a quarter turn about x)."""
    doc = copy.deepcopy(doc2)
    doc["dimension"] = 3
    for p in doc["particles"]:
        p["pos"] = [p["pos"][0], 0.0, p["pos"][1]]
        if "vel" in p:
            p["vel"] = [p["vel"][0], 0.0, p["vel"][1]]
        sup = p.get("support", [])
        sup = ["x", "y"] if sup in ("pin", True) else ([sup] if isinstance(sup, str) else list(sup))
        p["support"] = sorted({"x" if c == "x" else "z" for c in sup} | {"y"})
    for ld in doc.get("loads", []):
        ld["force"] = [ld["force"][0], 0.0, ld["force"][1]]
    if "gravity" in doc:
        doc["gravity"] = [doc["gravity"][0], 0.0, doc["gravity"][1]]
    return doc


def run(m, eff, dt, steps, integrator):
    st = m.state()
    a, st = reference.initial_accel(m, st, eff)
    for _ in range(steps):
        st, a, F, R = reference.step(m, st, a, dt, integrator, eff)
    return st, F, R


@pytest.mark.parametrize("integrator", ["verlet", "taylor2", "euler"])
def test_planar_truss_in_space_follows_its_2d_run(integrator):
    """The hyperstatic square with plasticity and damping, 2000 steps past its first yield."""
    doc2 = yaml.safe_load(open(scene_path("hyperstatic_square.yaml")))
    doc2["loads"][0]["ramp"] = 0.05                 # reach the yield load within the run
    m2 = build_model(parse_scene(copy.deepcopy(doc2), "sq.yaml"))
    m3 = build_model(parse_scene(in_vertical_plane(doc2), "sq.yaml"))
    eff = infer_effects(m2, None)
    assert {"plasticity", "damping", "loads", "rods"} <= eff
    dt = stability.auto_dt(m2, eff, 1.0)
    assert stability.auto_dt(m3, eff, 1.0) == dt
    s2, F2, R2 = run(m2, eff, dt, 2000, integrator)
    s3, F3, R3 = run(m3, eff, dt, 2000, integrator)
    assert (s2.eps_p != 0).any()                    # it yielded
    assert np.abs(s3.x[:, [0, 2]] - s2.x).max() <= 1e-12 * np.abs(s2.x).max()
    assert np.abs(s3.x[:, 1]).max() == 0.0
    assert np.abs(F3 - F2).max() <= 1e-9 * np.abs(F2).max()
    assert np.abs(s3.eps_p - s2.eps_p).max() <= 1e-9 * np.abs(s2.eps_p).max()
    assert np.abs(R3[:, [0, 2]] - R2).max() <= 1e-9 * np.abs(R2).max()


def test_oblique_oscillator_against_the_closed_form():
    """A mass on a rod pointing along (1, 2, 2)/3 from a pin, pushed along the rod: u = v0/ω sin ωt
    (axial motion is exactly linear). Velocity Verlet's phase error is ω³t·dt²/24."""
    e = np.array([1.0, 2.0, 2.0]) / 3.0
    L, EA, mass, v0 = 1.5, 1.0e6, 2.0, 0.01
    doc = {"format": "fpm-scene/1", "dimension": 3,
           "particles": [{"id": "A", "pos": [0, 0, 0], "support": "pin"},
                         {"id": "B", "pos": (L * e).tolist(), "vel": (v0 * e).tolist(), "mass": mass}],
           "rods": [{"id": "AB", "nodes": ["A", "B"], "EA": EA}]}
    m = build_model(parse_scene(doc, "osc.yaml"))
    w = np.sqrt(EA / L / mass)
    dt = 0.02 / w
    n = int(round(3 * 2 * np.pi / w / dt))          # three periods
    st, F, _ = run(m, {"rods"}, dt, n, "verlet")
    t = n * dt
    u = (st.x[1] - m.x0[1]) @ e
    assert np.abs(np.cross(st.x[1] - m.x0[1], e)).max() <= 1e-15    # stays on the rod's line
    amp = v0 / w
    assert abs(u - amp * np.sin(w * t)) <= 2 * amp * w ** 3 * t * dt ** 2 / 24 + 1e-15


def test_tripod_relaxes_to_the_direct_stiffness_answer():
    doc = yaml.safe_load(open(scene_path("tripod.yaml")))
    m = build_model(parse_scene(doc, "tripod.yaml"))
    m = m.with_changes(load_ramp=np.zeros(m.n_loads))             # full load at once
    eff = infer_effects(m, None)
    dt = stability.auto_dt(m, eff, 3.0)
    st, F, R = run(m, eff, dt, 3000, "verlet")
    s = statics.solve(m)
    # small displacements (0.1 mm on 3 m legs): the nonlinear answer within 0.2% of the largest
    assert np.abs(F - s["N"]).max() <= 2e-3 * np.abs(s["N"]).max()
    Fext = m.external_force(np.inf)
    assert np.abs(R.sum(axis=0) + Fext.sum(axis=0)).max() <= 2e-3 * np.abs(Fext).max()
