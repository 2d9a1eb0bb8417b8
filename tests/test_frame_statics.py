"""The exact linear frame solve (engine/analysis/frame_statics.py) against closed forms."""
import numpy as np
import pytest

from engine.analysis.frame_statics import solve_frame
from engine.analysis.statics import Mechanism

EI, EA, L, P = 2.0e6, 1.0e12, 3.0, 1.0e4


def line(n_el, supports, loads, release=None, length=L):
    """A straight beam along x split into n_el elements; supports {node: (x, y, rz)}, loads
    {node: (Fx, Fy, M)}."""
    n = n_el + 1
    x0 = np.stack([np.linspace(0, length, n), np.zeros(n)], axis=1)
    sup = np.zeros((n, 3), bool)
    for k, s in supports.items():
        sup[k] = s
    F = np.zeros((n, 3))
    for k, f in loads.items():
        F[k] = f
    nodes = np.stack([np.arange(n_el), np.arange(1, n)], axis=1)
    rel = np.zeros((n_el, 2), bool) if release is None else release
    return solve_frame(x0, sup, nodes, np.full(n_el, EA), np.full(n_el, EI), np.ones(n_el, bool), rel, F)


def test_cantilever_tip_deflection_and_rotation():
    # δ = PL³/3EI, θ = PL²/2EI (downward load, clockwise rotation), fixed-end moment PL
    for n_el in (1, 3):
        s = line(n_el, {0: (1, 1, 1)}, {n_el: (0, -P, 0)})
        assert s["u"][-1, 1] == pytest.approx(-P * L ** 3 / (3 * EI), rel=1e-9)
        assert s["u"][-1, 2] == pytest.approx(-P * L ** 2 / (2 * EI), rel=1e-9)
        assert s["reaction"][0] == pytest.approx([0, P, P * L], rel=1e-9, abs=1e-6)
        # the node exerts +PL (counter-clockwise) on the beam's fixed end; nothing at the tip
        assert s["moment"][0, 0] == pytest.approx(P * L, rel=1e-9)
        assert s["moment"][-1, 1] == pytest.approx(0, abs=1e-6)
        assert s["shear"] == pytest.approx([P] * n_el, rel=1e-9)


def test_cantilever_tip_moment():
    # a tip moment M: δ = ML²/2EI, θ = ML/EI
    M = 5e3
    s = line(2, {0: (1, 1, 1)}, {2: (0, 0, M)})
    assert s["u"][-1, 1] == pytest.approx(M * L ** 2 / (2 * EI), rel=1e-9)
    assert s["u"][-1, 2] == pytest.approx(M * L / EI, rel=1e-9)
    assert s["reaction"][0, 2] == pytest.approx(-M, rel=1e-9)


def test_fixed_fixed_beam_central_load():
    # δ = PL³/192EI at mid-span; end moments PL/8 hogging, PL/8 sagging at mid-span
    s = line(2, {0: (1, 1, 1), 2: (1, 1, 1)}, {1: (0, -P, 0)})
    assert s["u"][1, 1] == pytest.approx(-P * L ** 3 / (192 * EI), rel=1e-9)
    assert s["u"][1, 2] == pytest.approx(0, abs=1e-15)
    assert s["moment"][0, 0] == pytest.approx(P * L / 8, rel=1e-9)     # at A, ccw on the beam
    assert s["moment"][1, 1] == pytest.approx(-P * L / 8, rel=1e-9)    # at B, cw
    # at mid-span the sagging moment is PL/8: end moment of the second element's start
    assert s["moment"][1, 0] == pytest.approx(-P * L / 8, rel=1e-9)
    assert s["reaction"][:, 1][[0, 2]] == pytest.approx([P / 2, P / 2], rel=1e-9)


def test_propped_cantilever_central_load():
    # fixed at A, roller at B: M_A = 3PL/16, reaction at B = 5P/16
    s = line(2, {0: (1, 1, 1), 2: (0, 1, 0)}, {1: (0, -P, 0)})
    assert s["reaction"][0, 2] == pytest.approx(3 * P * L / 16, rel=1e-9)
    assert s["reaction"][2, 1] == pytest.approx(5 * P / 16, rel=1e-9)
    assert s["moment"][1, 1] == pytest.approx(0, abs=1e-6)
    # the same with the end released instead of the node free to rotate
    rel = np.array([[False, False], [False, True]])
    s2 = line(2, {0: (1, 1, 1), 2: (0, 1, 1)}, {1: (0, -P, 0)}, release=rel)
    assert s2["reaction"][0, 2] == pytest.approx(3 * P * L / 16, rel=1e-9)
    assert s2["reaction"][2, 2] == 0.0
    assert not s2["rotation_dof"][2]


def test_release_makes_a_hinge_and_a_mechanism():
    # two cantilevers joined by a hinge at mid-span (fixed both ends): a central load splits
    # equally, each half a cantilever with P/2 at its tip
    rel = np.array([[False, True], [False, False]])
    s = line(2, {0: (1, 1, 1), 2: (1, 1, 1)}, {1: (0, -P, 0)}, release=rel)
    h = L / 2
    assert s["u"][1, 1] == pytest.approx(-(P / 2) * h ** 3 / (3 * EI), rel=1e-9)
    assert s["moment"][0, 1] == 0.0
    assert s["reaction"][0, 2] == pytest.approx(P / 2 * h, rel=1e-9)
    # a simply supported beam with a hinge at mid-span is a mechanism
    with pytest.raises(Mechanism):
        line(2, {0: (1, 1, 0), 2: (0, 1, 0)}, {1: (0, -P, 0)}, release=rel)


def test_portal_frame_with_rigid_beam_sways_as_two_fixed_columns():
    # fixed bases, a very stiff beam: each column is fixed–fixed with sway Δ, shear H/2:
    # Δ = (H/2) h³ / (12 EI), column end moments (H/2)·h/2 = Hh/4
    h, b, H = 4.0, 6.0, 2e4
    x0 = np.array([[0, 0], [0, h], [b, h], [b, 0]], float)
    sup = np.zeros((4, 3), bool)
    sup[[0, 3]] = True
    nodes = np.array([[0, 1], [1, 2], [3, 2]])
    EIs = np.array([EI, EI * 1e6, EI])
    F = np.zeros((4, 3))
    F[1, 0] = H
    s = solve_frame(x0, sup, nodes, np.full(3, 1e14), EIs, np.ones(3, bool), np.zeros((3, 2), bool), F)
    assert s["u"][1, 0] == pytest.approx(H / 2 * h ** 3 / (12 * EI), rel=1e-6)
    assert s["reaction"][[0, 3], 2] == pytest.approx([H * h / 4] * 2, rel=1e-6)
    assert np.abs(s["moment"][[0, 2]]) == pytest.approx(np.full((2, 2), H * h / 4), rel=1e-6)
    # global equilibrium, moments about the origin included
    R = s["reaction"]
    # (EA/L ≈ 1e13 N/m against loads of 1e4 N: round-off of about 1e-9 relative)
    assert R[:, :2].sum(axis=0) == pytest.approx([-H, 0], abs=1e-8 * H)
    mom = R[:, 2].sum() + (x0[:, 0] * R[:, 1] - x0[:, 1] * R[:, 0]).sum() + (-h * H)
    assert mom == pytest.approx(0, abs=1e-8 * H * h)


def test_truss_rods_beside_beams_carry_axial_force_only():
    # a cantilever propped by a pinned diagonal tie: the tie's force balances the moment
    x0 = np.array([[0, 0], [L, 0], [0, L]], float)
    sup = np.zeros((3, 3), bool)
    sup[0] = (1, 1, 1)
    sup[2] = (1, 1, 0)
    nodes = np.array([[0, 1], [2, 1]])
    s = solve_frame(x0, sup, nodes, np.array([EA, EA]), np.array([1e-6 * EI, np.inf]),
                    np.array([True, False]), np.zeros((2, 2), bool), np.array([[0, 0, 0], [0, -P, 0], [0, 0, 0]]))
    # nearly all the load goes by the tie (a soft beam): tension P·√2
    assert s["N"][1] == pytest.approx(P * np.sqrt(2), rel=1e-6)
    assert not s["rotation_dof"][2]
