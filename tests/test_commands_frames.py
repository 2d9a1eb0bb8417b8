"""The window's building on frames (engine/session/commands.py): particles, beams, rods and loads
added and deleted on a scene with beams, the rotations carried through each edit, and a
cantilever built by the commands that bends as the closed form says (docs/frames.md)."""
import numpy as np
import pytest

from engine.session.commands import CommandError, Session
from engine.model.model import build_model
from tests.conftest import load

EI_IPE300 = 1.756e7      # [N m²] the shipped cantilever's beams


def cantilever_session():
    return Session.for_scene(load("cantilever.yaml"))


def test_a_cantilever_built_by_the_commands_deflects_PL3_over_3EI():
    """A second cantilever beside the shipped one, built as the window builds (clamp, four
    beams drawn one after the other, a tip load), run to the scene's equilibrium: the tip
    deflection PL³/(3EI) and rotation PL²/(2EI), the clamp's moment P·L. Euler–Bernoulli
    beams are exact for nodal loads in the linear theory; what is left is the co-rotational
    law's geometric non-linearity (of order θ² ≈ 1e-6 at θ = 1.1e-3 rad) and the equilibrium
    stop (the scene's tolerance, 1e-7 of the load). Measured: tip 7.2e-7 and rotation 6.0e-7
    relative off the closed forms after 122,000 steps (0.74 s simulated); asserted within 1e-5."""
    s = cantilever_session()
    L, P = 2.0, 1.0e4
    clamp = s.add_particle([0.0, 2.0])
    s.set_support(clamp, [True, True, True])
    prev = clamp
    for k in range(1, 5):
        j = s.add_particle([0.5 * k, 2.0])
        s.add_rod(prev, j, kind="beam", EI=EI_IPE300)
        prev = j
    s.add_load(prev, [0.0, -P])
    assert s.model.beams.is_beam.all() and s.model.beams.rz[clamp]
    s.run.step(200_000)                      # the equilibrium stop ends it at about 122,000
    st = s.state()
    assert st.x[prev, 1] - 2.0 == pytest.approx(-P * L ** 3 / (3 * EI_IPE300), rel=1e-5)
    assert st.rot["theta"][prev] == pytest.approx(-P * L ** 2 / (2 * EI_IPE300), rel=1e-5)
    s.sim.refresh()                          # the moments at this state (the window's order)
    d = s.sim.derived()
    first = s.model.rod_nodes[:, 0].tolist().index(clamp)
    assert d["moment"][first, 0] == pytest.approx(P * L, rel=1e-5)           # docs/frames.md: [P·L, 0]
    assert d["reaction_moment"][clamp] == pytest.approx(P * L, rel=1e-5)


def test_a_beam_added_to_a_turned_frame_starts_unbent():
    """As a new rod starts unstretched (its rest length the distance now), a new beam starts
    with no end moments where its ends have already turned (its βp row: its end rotations
    relative to the chord then)."""
    s = cantilever_session()
    s.run.step(100_000)
    d_tip = s.model.particle_ids.index("D")
    theta_D = s.state().rot["theta"][d_tip]
    assert theta_D < -1e-3                                # the tip has turned
    x = s.state().x[d_tip]
    e = s.add_particle([x[0] + 1.0, x[1]])
    r = s.add_rod(d_tip, e, kind="beam")
    s.run.step(1)
    s.sim.refresh()
    assert np.abs(s.sim.derived()["moment"][r]).max() < 1e-6 * 3.0e4       # against P·L = 30 kN m
    assert s.model.beams.EI[r] == EI_IPE300                                # the scene's beams' EI


def test_edits_carry_the_rotations_row_by_row():
    s = cantilever_session()
    s.run.step(20_000)
    before = s.state().rot
    n, R = s.model.n_particles, s.model.n_rods
    e = s.add_particle([4.0, 1.0])
    rot = s.state().rot
    assert len(rot["theta"]) == n + 1 and rot["theta"][e] == 0.0 and rot["omega"][e] == 0.0
    assert np.allclose(rot["theta"][:n], before["theta"], rtol=0, atol=1e-9)
    s.add_rod(s.model.particle_ids.index("D"), e)          # a truss rod in the frame
    assert s.state().rot["beta_p"].shape == (R + 1, 2) and not s.model.beams.is_beam[-1]
    s.add_load(e, [0.0, -1.0e3])
    s.remove_load(s.model.n_loads - 1)
    s.delete(("rod", s.model.rod_ids.index("BC")))
    assert "BC" not in s.model.rod_ids and s.state().rot["beta_p"].shape == (R, 2)
    s.delete(("particle", e))
    assert s.model.n_particles == n and len(s.state().rot["theta"]) == n
    s.run.step(10)
    assert np.isfinite(s.state().x).all()
    while s.undo():
        pass
    assert s.model.n_rods == R and s.model.n_particles == n


def test_a_truss_that_gains_a_beam_becomes_a_frame_and_loses_it_again():
    s = Session(build_model(load("hyperstatic_square.yaml")))
    s.run.step(100)
    assert s.model.beams is None and s.state().rot is None
    b, c = s.model.particle_ids.index("B"), s.model.particle_ids.index("C")
    e = s.add_particle([2.5, 0.75])
    first = s.add_rod(b, e, kind="beam")
    assert s.model.beams is not None and s.sim.plan.beams
    s.add_rod(c, e, kind="beam")
    rot = s.state().rot
    assert rot["theta"].shape == (5,) and rot["beta_p"].shape == (8, 2) and not rot["theta"].any()
    s.run.step(100)
    s.delete(("rod", first))
    s.delete(("rod", s.model.n_rods - 1))
    assert s.model.beams is None and s.state().rot is None and not s.sim.plan.beams
    s.run.step(100)
    assert np.isfinite(s.state().x).all()


def test_what_a_frame_still_refuses_is_one_line():
    s = cantilever_session()
    with pytest.raises(CommandError, match="is a beam's: add the rod as a beam"):
        s.add_rod(0, 2, EI=1.0e6)
    with pytest.raises(CommandError, match="a rod is a bar or a beam"):
        s.add_rod(0, 2, kind="cable")
    assert s.model.n_rods == 3


def test_a_frame_built_in_the_window_saves_as_a_frame(tmp_path):
    """`w` on a frame wrote a truss (no type, EI, release, rz): the saved scene reads back with
    the beams, their EI, releases, plastic moments, rz supports and nodal moments."""
    from engine.model.scene import load_scene
    sc = load("propped_cantilever.yaml")
    s = Session.for_scene(sc)
    e = s.add_particle([2.0, 1.5])
    s.add_rod(0, e, kind="beam", release="end", plastic_moment=5.0e4)
    s.set_support(e, [True, True, True])
    s.save(str(tmp_path / "edited.yaml"))
    m2 = build_model(load_scene(str(tmp_path / "edited.yaml")))
    b, b2 = s.model.beams, m2.beams
    assert m2.rod_ids == s.model.rod_ids and m2.particle_ids == s.model.particle_ids
    for key in ("is_beam", "EI", "release", "plastic_moment", "rz", "own_inertia", "load_moment"):
        assert np.array_equal(getattr(b2, key), getattr(b, key)), key
    assert np.array_equal(m2.support, s.model.support)


def test_a_beams_EI_edited_live_halves_the_tip_deflection():
    """set_rod(r, "EI", 2·EI) on every beam of the shipped cantilever (the panel's EI slider):
    the tip deflection at rest is PL³/(3·2EI) (measured 6.2e-7 off at the equilibrium stop,
    t = 0.52 s), asserted within the first test's 1e-5; a rod's EI is
    refused in one line (a truss rod's EI is its buckling load's, set in the scene)."""
    s = cantilever_session()
    for r in range(s.model.n_rods):
        s.set_rod(r, "EI", 2 * EI_IPE300)
    assert s.model.beams.EI.tolist() == [2 * EI_IPE300] * 3
    s.run.step(200_000)
    tip = s.model.particle_ids.index("D")
    assert s.state().x[tip, 1] == pytest.approx(-1.0e4 * 3.0 ** 3 / (3 * 2 * EI_IPE300), rel=1e-5)
    t = Session(build_model(load("hyperstatic_square.yaml")))
    with pytest.raises(CommandError, match="'EI' is a beam's: rod AB is not a beam"):
        t.set_rod(0, "EI", 1.0e5)
    with pytest.raises(CommandError, match="EI"):
        s.set_rod(0, "EI", -1.0)
