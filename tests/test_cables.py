"""Cables: `tension_only: true` on a rod or a material (docs/dynamics.md).

A slack cable carries exactly nothing and the rest of the structure behaves as without it, in
dynamic and static mode and in the parallel layouts; the kernels' cable law equals the NumPy
reference step to round-off through slack and taut phases; a pretensioned cable net under load
matches an iterative tension-only direct-stiffness solve written here; the structure check says
which cables must be taut; a slack cable is drawn dashed.
"""
import numpy as np
import pytest

from engine.core import reference
from engine.analysis import statics
from engine.model.model import build_model
from engine.run.runner import make_simulation, run, settings_for
from engine.model.scene import SceneError, load_scene

# The three-rod node of tests/test_member_loss.py with BN a cable 1 cm too long: slack under a
# load that moves N by 1e-5 m.
NODE = """
format: fpm-scene/1
name: Node with a slack cable
simulation: {{dt: auto, duration: 2.0, stop: equilibrium, tolerance: 1.0e-9, mode: {mode}}}
materials:
  steel: {{EA: 1.0e7, damping: 3.0e3}}
  cable: {{EA: 1.0e7, damping: 3.0e3, tension_only: true}}
particles:
  - {{id: A, pos: [-1.0, 1.0], support: [x, y]}}
  - {{id: B, pos: [0.0, 1.0], support: [x, y]}}
  - {{id: C, pos: [1.0, 1.0], support: [x, y]}}
  - {{id: N, pos: [0.0, 0.0], mass: 10.0}}
rods:
  - {{id: AN, nodes: [A, N], material: steel}}
  - {{id: BN, nodes: [B, N], material: cable, rest_length: {rest}}}
  - {{id: CN, nodes: [C, N], material: steel}}
loads:
  - {{node: N, force: [{fx}, -100.0], ramp: 0.05}}
"""


def node(mode="dynamic", rest=1.01, fx=30.0):
    return load_scene("node.yaml", text=NODE.format(mode=mode, rest=rest, fx=fx))


def settle(scene, layout="auto", **kw):
    model = build_model(scene)
    st = settings_for(scene, model, layout=layout, **kw)
    return model, run(make_simulation(model, st), st)


@pytest.mark.parametrize("mode,layout", [("dynamic", "fused"), ("static", "fused"), ("dynamic", "gather")])
def test_a_slack_cable_carries_exactly_zero_and_the_rest_is_the_structure_without_it(mode, layout):
    model, out = settle(node(mode), layout)
    assert out.status == "equilibrium", out.message
    f = out.derived["rod_force"]
    assert f[1] == 0.0                                   # exactly: slack (1 cm) under 1e-5 m of motion
    exact = statics.solve(model, rods=[0, 2])["N"]       # the structure without the cable
    # the exact geometry against the linear solve: ~5·ε = 5e-5 of the forces (strain 1e-5)
    assert np.abs(f - exact).max() < 1e-4 * np.abs(exact).max()
    assert out.energy["strain"] == pytest.approx(sum(0.5 * f[k] ** 2 * model.rest_length[k] / 1e7
                                                     for k in (0, 2)), rel=1e-3)


def test_taut_the_same_cable_is_an_ordinary_rod():
    model, out = settle(node(rest=1.0))
    exact = statics.solve(model)["N"]
    assert exact[1] > 0
    assert np.abs(out.derived["rod_force"] - exact).max() < 1e-4 * np.abs(exact).max()


def test_the_cable_law_equals_the_reference_step_through_slack_and_taut():
    # N swings: the cable (a hair short of taut) goes taut and slack again every period; a
    # plastic cable (yield in tension) takes a set and no set from slackness
    text = NODE.format(mode="dynamic", rest=1.0 + 2e-6, fx=0.0).replace(
        "cable: {EA: 1.0e7, damping: 3.0e3, tension_only: true}",
        "cable: {EA: 1.0e7, damping: 300.0, tension_only: true, yield_tension: 40.0, yield_compression: 1.0}")
    sched = ", ".join(f"[{0.01 * k:.2f}, {(3.0 if k % 2 else -1.0) if k else 0.0}]" for k in range(25))
    text = text.replace("ramp: 0.05", f"schedule: [{sched}]")
    scene = load_scene("swing.yaml", text=text)
    model = build_model(scene)
    st = settings_for(scene, model)
    sim = make_simulation(model, st)
    eff = st.effects
    state = model.state()
    a, state = reference.initial_accel(model, state, eff)
    sim.prime()
    taut = slack = 0
    for k in range(600):
        state, a, F, _ = reference.step(model, state, a, st.dt, st.integrator, eff)
        sim.advance(1)
        got = sim.get_state()
        assert np.abs(got.x - state.x).max() <= 1e-13 * 1.5
        assert np.abs(got.eps_p - state.eps_p).max() <= 1e-15
        F_engine = sim.derived()["rod_force"]
        assert F_engine[1] >= 0.0
        taut += F_engine[1] > 0
        slack += F_engine[1] == 0
    assert taut > 20 and slack > 20          # both phases, many times (measured: 46 taut steps)
    assert state.eps_p[1] > 0        # a tension set; compression never yields a cable


def net_scene(mode="dynamic", fy=-300.0, fx=250.0):
    """A pretensioned cable net: S1-N1-N2-S2 horizontal, T1-N1-B1 and T2-N2-B2 vertical, every
    cable 1e-4 short of its span (pretension 100 N, EA = 1e6 N); loads at N1 and N2."""
    pts = {"S1": (0, 0), "N1": (1, 0), "N2": (2, 0), "S2": (3, 0), "T1": (1, 1), "B1": (1, -1),
           "T2": (2, 1), "B2": (2, -1)}
    cab = [("S1", "N1"), ("N1", "N2"), ("N2", "S2"), ("T1", "N1"), ("N1", "B1"), ("T2", "N2"), ("N2", "B2")]
    lines = ["format: fpm-scene/1", "name: Cable net",
             f"simulation: {{dt: auto, duration: 3.0, stop: equilibrium, tolerance: 1.0e-9, mode: {mode}}}",
             "materials:", "  cable: {EA: 1.0e6, damping: 100.0, tension_only: true}", "particles:"]
    for pid, (x, y) in pts.items():
        free = pid in ("N1", "N2")
        lines.append(f"  - {{id: {pid}, pos: [{x}.0, {y}.0]" + (", mass: 1.0}" if free else ", support: [x, y]}"))
    lines.append("rods:")
    for a, b in cab:
        lines.append(f"  - {{id: {a}{b}, nodes: [{a}, {b}], material: cable, rest_length: 0.9999}}")
    lines += ["loads:", f"  - {{node: N1, force: [0.0, {fy}], ramp: 0.1}}",
              f"  - {{node: N2, force: [{fx}, 0.0], ramp: 0.1}}"]
    return load_scene("net.yaml", text="\n".join(lines) + "\n")


def tension_only_solve(model, F):
    """The independent answer: linear direct stiffness on the taut cables, iterated — drop the
    cables whose force comes out negative, take back the slack ones the displacements stretch
    (ε = (L + e·Δu − L_rest)/L_rest > 0) — until the set no longer changes."""
    active = np.ones(model.n_rods, bool)
    for _ in range(50):
        sol = statics.solve(model, F=F, rods=np.flatnonzero(active))
        d = model.x0[model.rod_nodes[:, 1]] - model.x0[model.rod_nodes[:, 0]]
        L = np.hypot(*d.T)
        du = sol["u"][model.rod_nodes[:, 1]] - sol["u"][model.rod_nodes[:, 0]]
        stretch = L + (d / L[:, None] * du).sum(axis=1) - model.rest_length
        new = np.where(active, sol["N"] > 0, stretch > 0)
        if np.array_equal(new, active):
            return sol["N"] * active, active
        active = new
    raise AssertionError("the tension-only iteration did not settle")


@pytest.mark.parametrize("mode", ["dynamic", "static"])
def test_a_pretensioned_cable_net_under_load_against_an_iterative_tension_only_solve(mode):
    scene = net_scene(mode)
    model, out = settle(scene)
    assert out.status == "equilibrium", out.message
    exact, active = tension_only_solve(model, model.external_force(np.inf))
    assert not active.all() and active.sum() >= 4          # some slack, most taut: a real test
    f = out.derived["rod_force"]
    assert np.all(f[~active] == 0.0)
    # errors: the geometry (strains ~3e-4) and the pretension's geometric stiffness T/L (1e-4
    # of EA/L) that the linear solve leaves out; measured 3.5e-4 of the peak force in both modes
    assert np.abs(f - exact).max() < 1e-3 * np.abs(exact).max()


def test_tension_only_is_read_from_rods_and_materials_and_checked():
    model = build_model(node())
    assert list(model.cables) == [False, True, False]
    text = NODE.format(mode="dynamic", rest=1.0, fx=0.0).replace(
        "{id: AN, nodes: [A, N], material: steel}", "{id: AN, nodes: [A, N], material: steel, tension_only: true}")
    assert list(build_model(load_scene("n.yaml", text=text)).cables) == [True, True, False]
    bad = NODE.format(mode="dynamic", rest=1.0, fx=0.0).replace("tension_only: true", "tension_only: yes please")
    with pytest.raises(SceneError) as e:
        load_scene("bad.yaml", text=bad)
    assert str(e.value).startswith("bad.yaml: materials.cable.tension_only: expected true or false")


MAST = """
format: fpm-scene/1
name: Guyed mast
simulation: {dt: auto, duration: 1.0}
materials:
  mast: {EA: 2.0e9, damping: 2.0e4, mass_per_length: 50.0}
  guy: {EA: 2.0e7, damping: 2.0e3, mass_per_length: 2.0, tension_only: true}
particles:
  - {id: M0, pos: [0.0, 0.0], support: [x, y]}
  - {id: M1, pos: [0.0, 12.0]}
  - {id: G1, pos: [-8.0, 0.0], support: [x, y]}
  - {id: G2, pos: [8.0, 0.0], support: [x, y]}
rods:
  - {id: M0M1, nodes: [M0, M1], material: mast}
  - {id: G1M1, nodes: [G1, M1], material: guy}
  - {id: G2M1, nodes: [G2, M1], material: guy}
"""


def test_the_structure_check_says_which_cables_must_be_taut(tmp_path):
    from engine.analysis.check import check_structure
    # a mast held at its top by two guys: either guy alone holds it in the linear check, so
    # neither must be taut by itself, but with both slack the top is free
    c = check_structure(build_model(load_scene("mast.yaml", text=MAST)))
    assert c.stable and c.cables == [] and c.slack_mechanisms == 1
    assert "relies on its cables" in c.message
    j = c.to_json("Guyed mast")
    assert j["cables_must_be_taut"] == [] and j["mechanisms_with_cables_slack"] == 1
    # one guy only: it must be taut
    one = MAST.replace("  - {id: G2M1, nodes: [G2, M1], material: guy}\n", "")
    c = check_structure(build_model(load_scene("mast1.yaml", text=one)))
    assert c.stable and c.cables == ["G1M1"]
    assert "only while the cable G1M1 is taut" in c.message
    # a scene without cables: no cable keys (the check file of every other scene is unchanged)
    from tests.conftest import load
    assert "cables_must_be_taut" not in check_structure(build_model(load("two_bar.yaml"))).to_json("x")


def test_a_slack_cable_is_drawn_dashed():
    from render.animation import make_view
    from render.frame import GHOST, SLACK, build_frame, colour_scale, fit_camera
    scene = node()
    model, out = settle(scene)
    view = make_view(scene, model, None, (400, 300))
    camera = fit_camera(model, view)
    fr = build_frame(model, out.state, out.derived, view, camera, colour_scale(model), out.time)
    assert fr.rods[1][2] == GHOST and fr.rods[1][3] == 1          # the cable's own line: thin ghost
    dashes = fr.rods[model.n_rods:]
    assert len(dashes) >= 3 and all(d[2] == SLACK for d in dashes)
    assert "dashed: slack cable" in fr.legend
