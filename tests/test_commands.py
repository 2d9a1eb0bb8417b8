"""The command layer of `fpm view`, without a window: each command's effect on the simulation."""
import time

import numpy as np
import pytest

from engine.session.commands import CommandError, Session
from engine.model.model import build_model
from engine.model.scene import load_scene, parse_scene
from tests.conftest import load


@pytest.fixture
def session():
    return Session(build_model(load("hyperstatic_square.yaml")))


def test_edit_EA_mid_run_takes_effect_next_step(session):
    s = session
    s.run.step(2000)
    cd = s.model.rod_ids.index("CD")
    s.set_rod(cd, "EA", 2.0e8)
    s.run.step(1)
    st = s.state()
    a, b = s.model.rod_nodes[cd]
    L = np.hypot(*(st.x[b] - st.x[a]))
    eps = (L - s.model.rest_length[cd]) / s.model.rest_length[cd]
    F = s.sim.derived()["rod_force"][cd]
    assert F == pytest.approx(2.0e8 * (eps - st.eps_p[cd]), rel=1e-9)
    assert ("set_rod", {"rod": "CD", "key": "EA", "value": 2.0e8}) in s.log


def test_deleted_rod_takes_its_mass_share(session):
    s = session
    m0 = s.model.mass.copy()
    cd = s.model.rod_ids.index("CD")
    half = 0.5 * s.model.rod_mass[cd]
    s.delete(("rod", cd))
    c, d = s.model.particle_ids.index("C"), s.model.particle_ids.index("D")
    assert s.model.mass[c] == pytest.approx(m0[c] - half) and s.model.mass[d] == pytest.approx(m0[d] - half)
    assert "CD" not in s.model.rod_ids and s.model.n_rods == 5
    assert s.sim.d.ctl.n_rods[None] == 5


def test_undo_restores_the_exact_model_and_redo_reapplies(session):
    s = session
    s.run.step(500)
    before_model, before_state = s.model, s.state()
    s.set_rod(0, "damping", 123.0)
    s.delete(("rod", 2))
    assert s.undo() and s.undo()
    assert s.model is before_model
    after = s.state()
    assert np.array_equal(after.x, before_state.x) and np.array_equal(after.eps_p, before_state.eps_p)
    assert s.redo() and s.model.damping[0] == 123.0


def test_save_and_reload_equal(session, tmp_path):
    s = session
    i = s.add_particle([3.0, 1.5], mass=2.0)
    s.add_rod(s.model.particle_ids.index("C"), i)
    s.set_particle(i, "support_y", True)
    path = tmp_path / "edited.yaml"
    s.save(str(path))
    m2 = build_model(load_scene(str(path)))
    m = s.model
    assert m2.particle_ids == m.particle_ids and m2.rod_ids == m.rod_ids
    for key in ("x0", "mass", "support", "rod_nodes", "rest_length", "EA", "yield_tension",
                "yield_compression", "damping", "load_node", "load_force"):
        a, b = getattr(m2, key), getattr(m, key)
        assert np.allclose(a, b, rtol=1e-12) if a.dtype.kind == "f" else np.array_equal(a, b), key


def test_rod_values_follow_the_loader(session, tmp_path):
    """A yield force of 0 is refused, as the loader refuses `yield_tension: 0`; inf is no limit,
    as the key left out; a saved scene is read back by the loader before it is written."""
    from engine.session.commands_scene import SceneWriteError, write_scene
    from engine.model.scene import SceneError
    s = session
    cd = s.model.rod_ids.index("CD")
    doc = s.scene_document()
    doc["rods"][cd]["yield_tension"] = 0.0
    with pytest.raises(SceneError, match=r"yield_tension: must be positive, got 0"):
        parse_scene(doc, "s.yaml")
    with pytest.raises(CommandError, match=r"^rod CD: yield_tension: must be positive, got 0$"):
        s.set_rod(cd, "yield_tension", 0.0)
    with pytest.raises(SceneWriteError, match=r"yield_tension: must be positive"):
        write_scene(str(tmp_path / "bad.yaml"), doc)
    assert not (tmp_path / "bad.yaml").exists()
    assert np.isfinite(s.model.yield_tension[cd])
    s.set_rod(cd, "yield_tension", np.inf)
    s.save(str(tmp_path / "elastic.yaml"))
    assert "yield_tension" not in s.scene_document()["rods"][cd]
    assert np.isinf(build_model(load_scene(str(tmp_path / "elastic.yaml"))).yield_tension[cd])
    with pytest.raises(CommandError, match="damping: must not be negative"):
        s.set_rod(cd, "damping", -1.0)


def test_build_without_recompiling(session):
    s = session
    s.run.step(10)
    sim_before = s.sim
    t0 = time.perf_counter()
    i = s.add_particle([2.5, 0.5])
    s.add_rod(s.model.particle_ids.index("B"), i)
    s.add_rod(s.model.particle_ids.index("C"), i)
    s.run.step(10)
    took = time.perf_counter() - t0
    assert s.sim is sim_before        # same compiled kernels, bigger counts
    assert took < 1.0                 # no compile (a compile here costs ≈ 1 s)
    assert s.sim.d.ctl.n_particles[None] == 5 and s.sim.d.ctl.n_rods[None] == 8


def test_load_factor_slider_makes_cd_yield():
    s = Session(build_model(load("hyperstatic_square.yaml")))
    s.set_load_factor(0.8)             # 208 kN < 240 kN: elastic
    s.run.step(40000)
    assert not np.any(s.state().eps_p)
    s.set_load_factor(1.0)             # 260 kN: CD yields
    s.run.step(40000)
    cd = s.model.rod_ids.index("CD")
    assert s.state().eps_p[cd] > 0 and np.count_nonzero(s.state().eps_p) == 1


def test_toggle_damping_changes_the_step(session):
    """Damping off: the rods dissipate nothing; on again: they do."""
    s = session
    s.set_effect("damping", False)
    s.run.step(3000)
    e = s.sim.measure()
    assert e["dissipated_damping"] == 0.0 and e["kinetic"] > 0
    s.set_effect("damping", True)
    s.run.step(3000)
    assert s.sim.measure()["dissipated_damping"] > 0


def test_toggle_gravity_changes_the_step():
    """The square with gravity: switched off, the free corner B falls less (same start, undo)."""
    m = build_model(load("hyperstatic_square.yaml"))
    s = Session(m.with_changes(gravity=np.array([0.0, -9.81])))
    b = s.model.particle_ids.index("B")
    s.set_effect("gravity", False)
    s.run.step(2000)
    y_off = s.state().x[b, 1]
    assert s.undo() and s.sim.t == 0.0
    s.run.step(2000)
    assert s.state().x[b, 1] < y_off


def test_the_printed_passes_are_the_plans(session):
    """The one check of names: what the event log prints is `stages.passes` of the plan run."""
    from engine.core.stages import passes
    s = session
    s.set_effect("gravity", True)
    name, details = s.log[-1]
    assert name == "effect" and details["passes"] == list(passes(s.sim.plan))


def test_removing_and_adding_loads_moves_the_node(session):
    """Without its load the square stays where it is; a load at B then moves B along it."""
    s = session
    s.remove_load(0)
    assert s.model.n_loads == 0 and s.base_load_force.shape == (0, 2)
    s.run.step(500)
    x0 = s.state().x.copy()
    assert np.array_equal(x0, s.model.x0)
    b = s.model.particle_ids.index("B")
    s.add_load(b, [0.0, -1.0e5])
    s.run.step(500)
    assert s.state().x[b, 1] < x0[b, 1] - 1e-6
    assert s.undo() and s.model.n_loads == 0
    s.reset()                                  # the scene's load again, at its base value
    s.set_load_factor(0.5)
    assert s.model.n_loads == 1 and s.model.load_force[0] == pytest.approx([130e3, 0.0])


def test_deleting_the_only_damped_rod_leaves_no_damping():
    """Damping on one rod only: deleted, the square dissipates nothing in damping."""
    m = build_model(load("hyperstatic_square.yaml"))
    damping = np.zeros(m.n_rods)
    cd = m.rod_ids.index("CD")
    damping[cd] = 2.0e4
    s = Session(m.with_changes(damping=damping))
    s.run.step(2000)
    assert s.sim.measure()["dissipated_damping"] > 0
    s.delete(("rod", cd))
    s.sim.reset_ledgers()
    s.run.step(2000)
    assert s.sim.measure()["dissipated_damping"] == 0.0


def test_drag_is_a_kinematic_grab(session):
    s = session
    b = s.model.particle_ids.index("B")
    s.grab_start(b)
    s.grab_move([1.52, 0.01])
    s.run.step(50)
    assert s.state().x[b] == pytest.approx([1.52, 0.01])
    assert np.hypot(*s.sim.derived()["reaction"][b]) > 0      # the hand holds it
    s.grab_end()
    assert not s.model.support[b].any()


def test_bad_edits_are_refused(session):
    with pytest.raises(CommandError):
        session.set_rod(0, "EA", -1)
    empty = Session(build_model(parse_scene({"format": "fpm-scene/1"}, "e.yaml")))
    i = empty.add_particle([0, 0], mass=0.0 + 1.0)
    with pytest.raises(CommandError):
        empty.set_particle(i, "mass", 0.0)


def test_window_force_method_mode_draws_three_stages():
    """The window's force-method mode (no window needed to draw its frames)."""
    from render.window import ViewerApp
    from render.animation import make_view
    scene = load("hyperstatic_square.yaml")
    m = build_model(scene)
    app = ViewerApp(Session(m), make_view(scene, m, None, (600, 500)), scene.name, size=(880, 500))
    app.run_force_method("rod:CD")
    assert any("X = 233.08 kN" in line for line in app.fm)
    imgs = []
    for k in range(3):
        app.fm_stage = k
        imgs.append(np.asarray(app.frame_image().convert("L"), float))
    assert all(im.std() > 10 for im in imgs)
    assert np.abs(imgs[0] - imgs[1]).mean() > 1 and np.abs(imgs[1] - imgs[2]).mean() > 1
    app.fm_stage = None
    assert app.frame_image().size == (app.cw, app.H)     # the live frame, canvas-sized


def test_load_magnitude_and_direction(session):
    s = session
    c = s.model.particle_ids.index("C")
    s.set_load(0, 100e3, 90.0)                 # 100 kN straight up at C
    assert s.model.load_force[0] == pytest.approx([0.0, 100e3], abs=1e-6)
    s.set_load_factor(2.0)
    assert s.model.load_force[0] == pytest.approx([0.0, 200e3], abs=1e-6)
    assert s.model.load_node[0] == c
