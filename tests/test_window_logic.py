"""The window's logic without a window: build-mode clicks, real-time pacing, divergence and
collapse diagnosis (render/window/app2d.py, render/window/state.py on a live Session)."""
import math

import numpy as np
import pytest

from engine.session.commands import CommandError, Session
from engine.model.model import build_model
from engine.model.scene import parse_scene
from tests.conftest import load


def app_for(scene):
    from render.window import ViewerApp
    from render.animation import make_view
    m = build_model(scene)
    return ViewerApp(Session.for_scene(scene, m), make_view(scene, m, None, (870, 720)),
                     scene.name, size=(1280, 720))


def click(app, x, y):
    app.on_click((x / app.W, 1 - y / app.H))


def test_clicks_round_a_triangle_make_three_rods_and_undo_empties():
    app = app_for(parse_scene({"format": "fpm-scene/1", "name": "New"}, "new.yaml"))
    s = app.s
    pts = [(200, 520), (520, 520), (360, 260)]
    for p in pts:
        assert app.status_line().startswith("click empty space: add particle")
        click(app, *p)
    assert s.model.particle_ids == ["N1", "N2", "N3"]
    for p in pts + [pts[0]]:
        click(app, *p)
    assert s.model.n_rods == 3
    assert {frozenset(s.model.rod_nodes[r]) for r in range(3)} == {frozenset(p) for p in ((0, 1), (1, 2), (2, 0))}
    assert app.status_line().startswith("rod from N1")
    click(app, *pts[1])                                   # N1–N2 exists: refused, said so
    assert s.model.n_rods == 3 and "already joins" in app.message
    with pytest.raises(CommandError):
        s.add_rod(1, 0)
    assert s.model.damping[0] > 0                         # a first rod is damped like a lecture scene
    app.end_chain()
    s.select(("particle", 0))
    app.on_key("f")
    assert s.model.support[0].all()
    for _ in range(7):
        app.on_key("z")
    assert s.model.n_particles == 0 and s.model.n_rods == 0


def test_real_time_pacing_follows_the_wall_clock_times_the_speed(monkeypatch):
    # the pacing arithmetic, not the stepping budget: a loaded test host must not make the
    # budget's cap bite (it is what keeps a slow machine's window responsive)
    import render.window.state
    monkeypatch.setattr(render.window.state, "SIM_BUDGET", 10.0)
    app = app_for(load("hyperstatic_square.yaml"))
    s, mon = app.s, app.mon
    s.running = True
    mon.advance(0.01)                                     # compiles; the first advance is capped
    mon.advance(0.01)
    mon.speed = 0.5
    t0 = s.sim.t
    for _ in range(10):
        mon.advance(0.04)
    assert s.sim.t - t0 == pytest.approx(10 * 0.04 * 0.5, abs=1.01 * s.sim.dt)
    assert "slow motion" in mon.real_time_text()


def test_a_too_large_dt_is_diagnosed_with_the_rod_and_the_stable_dt():
    app = app_for(load("hyperstatic_square.yaml"))
    s, mon = app.s, app.mon
    s.set_dt_fraction(1.6)                                # 1.6 × the stable limit
    s.running = True
    for _ in range(400):
        mon.advance(0.05)
        if mon.status:
            break
    assert mon.status == "diverged" and not s.running
    assert "too large for rod" in mon.message and "stable dt" in mon.message
    st = s.state()
    assert np.isfinite(st.x).all()                        # the last finite state is kept


def test_overload_collapse_is_diagnosed_with_the_yield_order():
    app = app_for(load("hyperstatic_square.yaml"))
    s, mon = app.s, app.mon
    s.set_load_factor(2.6)                                # 676 kN: the diagonals yield too
    s.running = True
    for _ in range(400):
        mon.advance(0.05)
        if mon.status:
            break
    assert mon.status == "collapsed", mon.message
    # the run watch's words, as fpm run says them: "rods CD, then … reached their limits"
    names = mon.message.split("rods ")[1].split(" reached")[0].split(", then ")
    assert names[0] == "CD"                               # CD yields first (0.896·P in the linear solution)
    assert math.isfinite(s.sim.t) and s.sim.t < 4.0
    assert mon.closing_line() == f"status collapsed at t = {s.sim.t:.6g} s"


def test_the_lecture_load_does_not_collapse():
    app = app_for(load("hyperstatic_square.yaml"))
    s, mon = app.s, app.mon
    s.running = True
    for _ in range(80):                                   # 4 s: past the 2 s ramp, CD on its limit
        mon.advance(0.05)
    assert mon.status not in ("collapsed", "diverged") and s.sim.t > 1.9
    assert abs(mon.balance) < 1e-3                        # energy balance closes


def test_force_method_line_and_stage_picture():
    app = app_for(load("hyperstatic_square.yaml"))
    app.run_force_method("rod:CD")
    assert any("X = 233.08 kN" in line for line in app.fm) and any("m/N" in line for line in app.fm)
    assert all(len(line) <= 60 for line in app.fm)        # nothing cut in the panel

    class Canvas:
        def set_image(self, img):
            self.img = img
    cv = Canvas()
    app.draw_stage(cv)                                   # the stage as one still picture
    assert cv.img.shape == (app.W, app.H, 4) and cv.img.dtype == np.uint8
    assert cv.img[: app.cw, :, :3].std() > 10


def test_force_error_readout_at_rest_is_the_large_displacement_deviation():
    """The window's force-error readout on the two-bar truss, once at rest: the linear solution
    P/(2 sin 45°) against the engine, whose rest state is the exact (large-displacement)
    equilibrium: C sinks by δ with 2·EA·(L − L0)/L0 · (1 − δ)/L = P, L = √(1 + (1 − δ)²)."""
    from scipy.optimize import brentq
    app = app_for(load("two_bar.yaml"))
    s, mon = app.s, app.mon
    assert mon.force_text().endswith("once at rest")      # t = 0: loaded, not yet deformed
    s.running = True
    for _ in range(60):                                   # 3 s (damped: at rest after ~0.5 s)
        mon.advance(0.05)
        mon.accuracy_text()
    line = mon.accuracy_text()[2]
    assert line.endswith("% (at rest)"), line
    EA, P, L0 = 2.0e8, 1.0e4, math.sqrt(2)
    N = lambda d: EA * (math.hypot(1, 1 - d) - L0) / L0
    d = brentq(lambda d: 2 * N(d) * (1 - d) / math.hypot(1, 1 - d) + P, 0, 0.1)
    linear = P / (2 * math.sin(math.pi / 4))
    expected = abs(-N(d) - linear) / linear              # ≈ 3.5e-5: of the order of the strain
    shown = float(line.split("solution ")[1].split(" %")[0]) / 100
    assert shown == pytest.approx(expected, rel=0.01)    # 3 digits shown; equilibrium to 1e-7


def test_force_error_readout_says_why_there_is_no_linear_solution():
    from render.window.state import linear_forces
    m = build_model(load("hyperstatic_square.yaml"))     # 260 kN: CD yields
    assert linear_forces(m, frozenset({"rods", "loads"})) == (None, "rods yield under the full load")
    small = m.with_changes(load_force=m.load_force * 0.01)
    N, why = linear_forces(small, frozenset({"rods", "loads"}))
    from engine.analysis import statics
    assert why == "" and N == pytest.approx(0.01 * statics.solve(m)["N"], rel=1e-9, abs=1e-9)
    assert linear_forces(small, frozenset({"rods", "loads", "collisions"}))[1] == "contacts"


def test_build_mode_draws_beams_on_a_frame_and_t_chooses_rod_or_beam():
    """On the cantilever (a frame) build mode draws beams: rigid ends, the scene's beams' EI
    (docs/frames.md); `t` switches the next member to a rod; `f` on a joint that turns goes
    pinned → clamped (rz) → free."""
    from render.window.keys import TABLES, lookup, mode
    assert lookup(TABLES[mode(2, True)], "t").action == "next_member"
    assert lookup(TABLES[mode(2, False)], "t") is None and lookup(TABLES[mode(3, True)], "t") is None
    app = app_for(load("cantilever.yaml"))
    s = app.s
    app.on_key("b")
    assert app.build_mode and app.member == "beam" and "start a beam" in app.status_line()
    d = s.model.particle_ids.index("D")
    click(app, *app.camera.px(s.model.x0[d]))             # start at the tip D
    click(app, *app.camera.px(s.model.x0[d] + [0.0, 1.0]))   # empty space 1 m above: N5 and a beam
    b = s.model.beams
    assert s.model.particle_ids[-1] == "N5" and s.model.rod_nodes[-1].tolist() == [d, 4]
    assert b.is_beam[-1] and b.EI[-1] == 1.756e7 and not b.release[-1].any()
    assert app.message.startswith("added N5 and beam")
    app.on_key("t")
    assert app.member == "rod" and "rod from N5" in app.status_line()
    click(app, *app.camera.px(s.model.x0[d] + [1.0, 1.0]))   # N6, joined by a rod
    assert not s.model.beams.is_beam[-1] and s.model.n_rods == 5
    app.end_chain()
    s.select(("particle", 4))                             # N5 turns with its beam
    for expect in ([True, True, False], [True, True, True], [False, False, False]):
        app.on_key("f")
        assert [*s.model.support[4], bool(s.model.beams.rz[4])] == expect
        assert s.log[-1][1]["support"] == [c for c, on in zip(("x", "y", "rz"), expect) if on]   # --log
    s.run.step(200)
    assert np.isfinite(s.state().x).all()
    from tests.test_window_loop import FakeGui
    s.select(("rod", 3))                                  # the beam D–N5: its EI and end moments
    gui = FakeGui()
    app.panel(gui)
    assert any(line.startswith("beam: EI = 17.56 MN m2   M = ") for line in gui.lines), gui.lines


def test_force_error_readout_on_a_frame_measures_the_bending_too():
    """The cantilever's axial forces are zero to round-off in the linear solution: measured
    alone, the readout said 3.53e12 %. With the end moments (over L0) beside them it is the
    large-rotation deviation: the tip load's component along the turned chord, P·sin θ with
    θ ≈ 2.4e-3 rad on the last beam, against the largest M/L0, P·L/L0 = 3P (measured: 0.0823 %,
    CD's axial force 24.7 N; the moments agree to 1e-6)."""
    app = app_for(load("cantilever.yaml"))
    s, mon = app.s, app.mon
    s.running = True
    for _ in range(60):                                   # 3 s: at rest (the equilibrium stop) by ~1 s
        mon.advance(0.05)
        mon.accuracy_text()
    line = mon.accuracy_text()[2]
    assert line.endswith("% (at rest)"), line
    shown = float(line.split("solution ")[1].split(" %")[0]) / 100
    N_tip = abs(s.sim.derived()["rod_force"]).max()       # the linear solution's is 0
    assert shown == pytest.approx(N_tip / 3.0e4, rel=0.01)   # 3 digits shown
