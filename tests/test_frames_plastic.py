"""Plastic hinges (plastic_moment): collapse loads against the textbook mechanisms (virtual work),
and the collapse watch counting hinges."""
import numpy as np
import pytest
import yaml

from engine.analysis.check import check_structure
from engine.model.model import build_model
from engine.run.runner import make_simulation, settings_for
from engine.model.scene import parse_scene
from tests.conftest import simulate

MP = 1.0e5          # [N m]

BEAM = """
format: fpm-scene/1
name: Fixed-ended beam
simulation: {duration: 3.0}
materials:
  steel: {type: beam, EA: 2.0e9, EI: 2.0e7, mass_per_length: 80, damping: 4.0e4, plastic_moment: 1.0e5}
particles:
  - {id: A, pos: [0, 0], support: fixed}
  - {id: M, pos: [2, 0]}
  - {id: B, pos: [4, 0], support: [y, rz]}
rods:
  - {id: AM, nodes: [A, M], material: steel}
  - {id: MB, nodes: [M, B], material: steel}
loads:
  - {node: M, force: [0, -1.0], ramp: 3.0}
"""

PORTAL = """
format: fpm-scene/1
name: Portal frame, plastic
simulation: {duration: 3.0}
materials:
  steel: {type: beam, EA: 2.0e9, EI: 2.0e7, mass_per_length: 80, damping: 4.0e4, plastic_moment: 1.0e5}
particles:
  - {id: A, pos: [0, 0], support: fixed}
  - {id: B, pos: [0, 4]}
  - {id: M, pos: [3, 4]}
  - {id: C, pos: [6, 4]}
  - {id: D, pos: [6, 0], support: fixed}
rods:
  - {id: AB, nodes: [A, B], material: steel}
  - {id: BM, nodes: [B, M], material: steel}
  - {id: MC, nodes: [M, C], material: steel}
  - {id: DC, nodes: [D, C], material: steel}
loads:
  - {node: B, force: [1.0, 0], ramp: 3.0}
  - {node: M, force: [0, -1.0], ramp: 3.0}
"""


def mechanism_load(text, loads, ramp=6.0):
    """Ramp the loads (each a {node: (Fx, Fy)} at the ramp's end) over `ramp` seconds; return the
    load factor (fraction of the final loads) at which the hinges first make a mechanism, and the
    hinges then. Quasi-static: the lag of the response behind the load raises the reading, on the
    portal's combined mechanism by 2.5%, 1.3% and 0.5% with ramps of 3, 6 and 12 s (measured)."""
    doc = yaml.safe_load(text)
    for ld in doc["loads"]:
        ld["force"] = list(loads.get(ld["node"], (0.0, 0.0)))
        ld["ramp"] = ramp
    doc["simulation"]["duration"] = ramp
    scene = parse_scene(doc, "plastic.yaml")
    model = build_model(scene)
    st = settings_for(scene, model)
    sim = make_simulation(model, st)
    chunk = max(1, int(ramp / st.dt / 600))
    while sim.t < ramp:
        sim.advance(chunk)
        sim.refresh()
        h = sim.derived()["hinge"]
        if h.any() and check_structure(model, max_modes=1, hinges=h).count:
            return sim.t / ramp, h
    return None, None


def test_fixed_ended_beam_collapses_at_8Mp_over_L():
    # central load P on span L = 4 (one end free to slide, so no catenary action):
    # hinges at both ends and under the load, P_c = 8 Mp / L
    Pc = 8 * MP / 4.0
    lam, h = mechanism_load(BEAM, {"M": (0.0, -1.25 * Pc)})
    assert lam * 1.25 == pytest.approx(1.0, abs=0.02)
    assert h.tolist() == [[True, True], [True, True]]


@pytest.mark.parametrize("name, loads, textbook, hinged", [
    # beam mechanism: V·(L/2)θ = 4Mpθ, V = 8Mp/L
    ("beam", {"M": (0.0, -1.0)}, 8 * MP / 6.0, {"B", "M", "C"}),
    # sway mechanism: H·h·θ = 4Mpθ, H = 4Mp/h
    ("sway", {"B": (1.0, 0.0)}, 4 * MP / 4.0, {"A", "B", "C", "D"}),
    # combined, V = H: H·h·θ + V·(L/2)θ = 6Mpθ, λ = 6Mp/(h + L/2)
    ("combined", {"B": (1.0, 0.0), "M": (0.0, -1.0)}, 6 * MP / (4.0 + 3.0), {"A", "M", "C", "D"}),
])
def test_portal_frame_mechanisms_at_their_textbook_loads(name, loads, textbook, hinged):
    top = 1.25 * textbook
    lam, h = mechanism_load(PORTAL, {k: (v[0] * top, v[1] * top) for k, v in loads.items()})
    assert lam is not None
    assert lam * 1.25 == pytest.approx(1.0, abs=0.02)
    m = build_model(parse_scene(yaml.safe_load(PORTAL), "p.yaml"))
    where = {m.particle_ids[m.rod_nodes[r, e]] for r, e in zip(*np.nonzero(h))}
    assert where == hinged


def test_collapse_status_names_the_hinges():
    # a constant load 10% above P_c: the beam mechanism runs away and the watch calls it collapse
    doc = yaml.safe_load(BEAM)
    doc["loads"] = [{"node": "M", "force": [0, -1.1 * 8 * MP / 4.0]}]
    doc["simulation"] = {"duration": 2.0}
    m, st, out = simulate(parse_scene(doc, "beam.yaml"))
    assert out.status == "collapsed", out.message
    assert "hinges" in out.message and "AM at A" in out.message
    # under 90% of it the beam stays elastic and comes to rest
    doc["loads"] = [{"node": "M", "force": [0, -0.9 * 8 * MP / 4.0]}]
    doc["simulation"] = {"duration": 10.0, "stop": "equilibrium", "tolerance": 1e-6}
    m, st, out = simulate(parse_scene(doc, "beam.yaml"))
    assert out.status == "equilibrium", out.message
    assert not out.derived["hinge"].any()
    assert np.abs(out.derived["moment"]).max() == pytest.approx(0.9 * MP, rel=1e-3)


def test_unloading_is_elastic_and_leaves_a_residual_moment():
    # load past first hinge and back to zero: the plastic end rotations stay, and the moments
    # left are self-equilibrated (no load: zero reactions' resultant), within Mp
    doc = yaml.safe_load(PORTAL)
    doc["loads"] = [{"node": "B", "force": [1.15e5, 0], "schedule": [[0, 0], [1.5, 0.85], [3.0, 0.0]]}]
    doc["simulation"] = {"duration": 6.0, "stop": "equilibrium", "tolerance": 1e-7}
    m, st, out = simulate(parse_scene(doc, "p.yaml"))
    assert out.status == "equilibrium", out.message
    bp = out.state.rot["beta_p"]
    assert np.abs(bp).max() > 0                        # hinges formed on the way
    M = out.derived["moment"]
    assert 0.01 * MP < np.abs(M).max() < MP            # residual moments, below Mp
    R = out.derived["reaction"][m.support.any(axis=1)]
    assert np.abs(R.sum(axis=0)).max() < 1e-4 * MP


def test_two_bay_lecture_scene_collapses_by_the_combined_mechanism_at_its_textbook_load():
    # scenes/two_bay_collapse.yaml: H at B and V at each mid-span, H = V; h = 4, L = 6. Virtual
    # work, a sway θ: the beam mechanism V = 8Mp/L (4θ of hinges against V·(L/2)θ), the sway
    # H = 6Mp/h (six hinges θ), sway with one bay's beam mechanism 9Mp/(h + L/2), and the combined
    # one with both bays: hinges θ at the three bases, 2θ at both mid-spans and at both girders'
    # right ends, 11Mp·θ = H·h·θ + 2·V·(L/2)·θ, so H = V = 11Mp/(h + L): the lowest, it governs
    text = open("scenes/two_bay_collapse.yaml").read()
    Mp = float(yaml.safe_load(text)["materials"]["ipe300"]["plastic_moment"])  # YAML 1.1 reads 2.23e5 as text
    h, L = 4.0, 6.0
    textbook = 11 * Mp / (h + L)
    assert textbook < min(8 * Mp / L, 6 * Mp / h, 9 * Mp / (h + L / 2))
    top = 1.25 * textbook
    lam, hinges = mechanism_load(text, {"B": (top, 0.0), "M1": (0.0, -top), "M2": (0.0, -top)})
    assert lam is not None
    assert lam * 1.25 == pytest.approx(1.0, abs=0.02)
    m = build_model(parse_scene(yaml.safe_load(text), "two_bay.yaml"))
    where = {(m.rod_ids[r], m.particle_ids[m.rod_nodes[r, e]]) for r, e in zip(*np.nonzero(hinges))}
    assert {p for _, p in where} == {"A", "D", "F", "M1", "M2", "C", "E"}
    # at the inner joint C it is the left girder's end that hinges (the right girder turns with C)
    assert ("M1C", "C") in where and ("CM2", "C") not in where
