"""Frames in the engine against the exact linear frame solve (engine/analysis/frame_statics.py), and a
cantilever at large deflection against the elastica (an independent ODE solve)."""
import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from engine.analysis import frame_statics
from engine.model.model import build_model
from engine.model.scene import parse_scene
from tests.conftest import simulate

PORTAL = """
format: fpm-scene/1
name: Portal frame
simulation: {mode: static, stop: equilibrium, tolerance: 1.0e-8, duration: 10}
materials:
  col: {type: beam, EA: 4.0e9, EI: 8.0e6, mass_per_length: 60}
  gird: {type: beam, EA: 4.0e9, EI: 1.6e7, mass_per_length: 80}
particles:
  - {id: A, pos: [0, 0], support: fixed}
  - {id: B, pos: [0, 4]}
  - {id: M, pos: [3, 4]}
  - {id: C, pos: [6, 4]}
  - {id: D, pos: [6, 0], support: [x, y]}
rods:
  - {id: AB, nodes: [A, B], material: col}
  - {id: BM, nodes: [B, M], material: gird}
  - {id: MC, nodes: [M, C], material: gird}
  - {id: DC, nodes: [D, C], material: col}
loads:
  - {node: B, force: [200, 0]}
  - {node: M, force: [0, -500]}
  - {node: C, moment: 100}
"""

# an L-shaped frame: a column fixed at A, a beam from its top B to a pin at C, with a tie BD
TWO_BAR = """
format: fpm-scene/1
name: Two-bar frame
simulation: {stop: equilibrium, tolerance: 1.0e-7, duration: 20}
materials:
  steel: {type: beam, EA: 2.0e9, EI: 4.0e6, mass_per_length: 50, damping: 2.0e4}
particles:
  - {id: A, pos: [0, 0], support: fixed}
  - {id: B, pos: [0, 3]}
  - {id: C, pos: [4, 3], support: [x, y]}
rods:
  - {id: AB, nodes: [A, B], material: steel}
  - {id: BC, nodes: [B, C], material: steel}
loads:
  - {node: B, force: [300, -400], ramp: 0.5}
  - {node: B, moment: -150, ramp: 0.5}
"""


def compare(text, rel=1e-3):
    scene = parse_scene(yaml.safe_load(text), "frame.yaml")
    m, st, out = simulate(scene)
    assert out.status == "equilibrium", out.message
    ex = frame_statics.solve(m)
    d = out.derived
    u = out.state.x - m.x0
    scale = lambda a: rel * np.abs(a).max()
    assert np.abs(u - ex["u"][:, :2]).max() <= scale(ex["u"][:, :2])
    turn = ex["rotation_dof"] & ~m.beams.rz
    assert np.abs(out.state.rot["theta"][turn] - ex["u"][turn, 2]).max() <= scale(ex["u"][turn, 2])
    assert np.abs(d["moment"] - ex["moment"]).max() <= scale(ex["moment"])
    assert np.abs(d["shear"] - ex["shear"]).max() <= scale(ex["shear"])
    assert np.abs(d["rod_force"] - ex["N"]).max() <= scale(ex["N"])
    R = np.concatenate([np.where(m.support, d["reaction"], 0), d["reaction_moment"][:, None]], axis=1)
    assert np.abs(R - ex["reaction"]).max() <= scale(ex["reaction"])
    e = out.energy
    supplied = e["work_external"] if "work_external" in e else e["work_loads"]
    if st.mode == "dynamic":       # (static mode's kinetic damping takes energy off the ledger)
        assert e["kinetic"] + e["strain"] + e["dissipated_damping"] == pytest.approx(supplied, rel=1e-2)
    return m, out, ex


def test_portal_frame_static_mode_matches_the_frame_solve():
    m, out, ex = compare(PORTAL)
    # the sway, the moment at the fixed base and the pinned base's zero moment, from the solve
    assert out.derived["reaction_moment"][m.particle_ids.index("D")] == 0.0
    assert ex["u"][1, 0] > 0


def test_two_bar_frame_dynamic_to_equilibrium_matches_the_frame_solve():
    compare(TWO_BAR)


# a fixed-base two-bay frame (the lecture scene scenes/two_bay_collapse.yaml's geometry, elastic:
# no plastic moment): three columns share the sway, the inner one carries both girders' ends. The
# loads are small because the engine is geometrically exact and the solve linear: the columns'
# compression amplifies the sway by about 1/(1 - P/Pcr), P/Pcr ≈ 5e4 N / 2e7 N ≈ 2.6e-3 at 20 kN
# loads (measured there: the sway 0.22% above the solve's). At 200 N it is ≈ 2.6e-5, well inside
# compare's 1e-3
TWO_BAY = """
format: fpm-scene/1
name: Two-bay frame, elastic
simulation: {mode: static, stop: equilibrium, tolerance: 1.0e-8, duration: 10}
materials:
  ipe300: {type: beam, EA: 1.13e9, EI: 1.756e7, mass_per_length: 42.2}
particles:
  - {id: A, pos: [0.0, 0.0], support: fixed}
  - {id: B, pos: [0.0, 4.0]}
  - {id: M1, pos: [3.0, 4.0]}
  - {id: C, pos: [6.0, 4.0]}
  - {id: M2, pos: [9.0, 4.0]}
  - {id: E, pos: [12.0, 4.0]}
  - {id: D, pos: [6.0, 0.0], support: fixed}
  - {id: F, pos: [12.0, 0.0], support: fixed}
rods:
  - {id: AB, nodes: [A, B], material: ipe300}
  - {id: DC, nodes: [D, C], material: ipe300}
  - {id: FE, nodes: [F, E], material: ipe300}
  - {id: BM1, nodes: [B, M1], material: ipe300}
  - {id: M1C, nodes: [M1, C], material: ipe300}
  - {id: CM2, nodes: [C, M2], material: ipe300}
  - {id: M2E, nodes: [M2, E], material: ipe300}
loads:
  - {node: B, force: [200, 0.0]}
  - {node: M1, force: [0.0, -200]}
  - {node: M2, force: [0.0, -300]}
"""


def test_two_bay_frame_static_mode_matches_the_frame_solve():
    m, out, ex = compare(TWO_BAY)
    # it sways with the wind, and the columns' base moments share the overturning: none is zero
    ids = m.particle_ids
    assert ex["u"][ids.index("B"), 0] > 0 and ex["u"][ids.index("E"), 0] > 0
    assert np.all(np.abs(ex["reaction"][[ids.index(n) for n in "ADF"], 2]) > 10)


def elastica_tip(alpha):
    """Tip (x, y)/L of a cantilever under a tip load of fixed direction (downward), α = PL²/EI:
    EI θ'' = P cos θ, θ(0) = 0, θ'(L) = 0, shot on θ'(0) (s and lengths in units of L)."""
    def shoot(k0, full=False):
        f = lambda s, q: [q[1], alpha * np.cos(q[0]), np.cos(q[0]), np.sin(q[0])]
        sol = solve_ivp(f, (0, 1), [0.0, k0, 0.0, 0.0], rtol=1e-12, atol=1e-12)
        return sol.y[:, -1] if full else sol.y[1, -1]
    k0 = brentq(shoot, -alpha, 0.0, xtol=1e-14)
    q = shoot(k0, True)
    return q[2], q[3]


def test_cantilever_under_a_large_tip_load_follows_the_elastica():
    L, EI, n, alpha = 2.0, 1.0e4, 20, 3.0
    P = alpha * EI / L ** 2
    parts = [{"id": f"N{k}", "pos": [L * k / n, 0.0]} for k in range(n + 1)]
    parts[0]["support"] = "fixed"
    rods = [{"id": f"E{k}", "nodes": [f"N{k}", f"N{k + 1}"], "material": "m"} for k in range(n)]
    doc = {"format": "fpm-scene/1", "name": "elastica",
           "simulation": {"mode": "static", "stop": "equilibrium", "tolerance": 1e-9},
           "materials": {"m": {"type": "beam", "EA": 1e10, "EI": EI, "mass_per_length": 10}},
           "particles": parts, "rods": rods, "loads": [{"node": f"N{n}", "force": [0, -P]}]}
    m, st, out = simulate(parse_scene(doc, "elastica.yaml"))
    assert out.status == "equilibrium", out.message
    x, y = elastica_tip(alpha)
    tip = out.state.x[-1] / L
    # the deflection is large: the linear answer PL³/3EI = L would be 1.0·L; the elastica ≈ 0.6·L
    assert -y > 0.5
    assert tip[1] == pytest.approx(y, rel=1e-2)
    assert 1 - tip[0] == pytest.approx(1 - x, rel=1e-2)
    # the fixed end carries the load and the moment P·(horizontal reach of the tip)
    assert out.derived["reaction_moment"][0] == pytest.approx(P * L * x, rel=1e-2)
