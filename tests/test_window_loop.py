"""The windows' one event loop and their key tables, without a display (render/window/loop.py,
keys.py): a fake GGUI window feeds presses, releases and the cursor to the loop of the 2D and the
3D window; the same key does the same in both, a refused edit is shown and never closes the
window, the help lists every key of the mode's table."""
import re

import numpy as np
import pytest

from engine.session.commands import CommandError, Session
from engine.model.model import build_model
from render.window import ViewerApp, ViewerApp3D, loop
from render.window.keys import TABLES, help_lines, key_label, lookup, mode
from tests.conftest import load


def app_for(name, cls=None):
    from render.animation import make_view
    sc = load(name)
    m = build_model(sc)
    cls = cls or (ViewerApp3D if m.dim == 3 else ViewerApp)
    return cls(Session(m, requested_effects=sc.effects), make_view(sc, m, None, (870, 720)), sc.name, size=(1280, 720))


class Event:
    def __init__(self, key):
        self.key = key


class FakeGui:
    """imgui, headless: buttons unpressed, check boxes and sliders keep their value unless set."""

    def __init__(self, checks=None):
        self.checks, self.lines, self.open = dict(checks or {}), [], 0

    def begin(self, *a):
        self.open += 1

    def end(self):
        self.open -= 1

    def text(self, line, color=None):
        self.lines.append(line)

    def button(self, label):
        return False

    def checkbox(self, label, value):
        return self.checks.get(label, value)

    def slider_float(self, label, value, lo, hi):
        return value

    def slider_int(self, label, value, lo, hi):
        return value


class FakeCanvas:
    """Every canvas call accepted and counted."""

    def __init__(self):
        self.calls = []

    def __getattr__(self, name):
        return lambda *a, **k: self.calls.append(name)


class FakeWindow:
    """ti.ui.Window's surface that the loop uses. `frames`: one dict per frame with the keys
    press, release (GGUI key names), cursor (GGUI x, y in [0, 1], y up), held (pressed keys)."""

    def __init__(self, frames, cursor=(0.1, 0.1)):
        self.frames, self.shown, self.saved = list(frames), 0, []
        self.cursor, self.running = cursor, True
        self.gui, self.canvas = FakeGui(), FakeCanvas()

    def _now(self):
        return self.frames[self.shown] if self.shown < len(self.frames) else {}

    def get_events(self, kind):
        return [Event(k) for k in self._now().get("press" if kind == loop.PRESS else "release", ())]

    def get_cursor_pos(self):
        return self._now().get("cursor", self.cursor)

    def is_pressed(self, key):
        return key in self._now().get("held", ())

    def get_gui(self):
        return self.gui

    def get_canvas(self):
        return self.canvas

    def save_image(self, path):
        self.saved.append(path)

    def show(self):
        self.shown += 1
        self.running = self.shown < len(self.frames)


def press(app, *keys, **frame):
    """One frame's events through the loop's event handling."""
    loop.handle_events(app, FakeWindow([{"press": keys, **frame}]))


def test_each_table_binds_a_key_once_and_each_action_is_a_method_of_its_window():
    assert set(TABLES) == {mode(2, False), mode(2, True), mode(3, False), mode(3, True)}
    for name, table in TABLES.items():
        keys = [k for b in table for k in b.keys]
        assert len(keys) == len(set(keys)), name
        cls = ViewerApp3D if name.startswith("3d") else ViewerApp
        for b in table:
            assert callable(getattr(cls, "do_" + b.action, None)), (name, b.action)


def test_a_key_bound_in_2d_and_3d_runs_the_same_action_in_both():
    for build in (False, True):
        t2, t3 = TABLES[mode(2, build)], TABLES[mode(3, build)]
        common = {k for b in t2 for k in b.keys} & {k for b in t3 for k in b.keys}
        assert {"Escape", "Up", "Down", " ", "+", "-", "h", "f", "z"} <= common
        for k in common:
            assert lookup(t2, k) == lookup(t3, k), k
    for table in TABLES.values():
        assert [lookup(table, k).action for k in ("Escape", "Up", "Down")] == ["escape", "load_up", "load_down"]


@pytest.mark.parametrize("name", ["hyperstatic_square.yaml", "tripod.yaml"])
def test_up_down_and_esc_do_the_same_in_2d_and_3d(name):
    app = app_for(name)
    s = app.s
    press(app, "Up")
    press(app, "Up", "Down", "Up")
    assert s.load_factor == pytest.approx(1.1 ** 2, rel=1e-12)
    assert np.allclose(s.model.load_force, s.base_load_force * 1.1 ** 2)
    app.build_mode, app.pending_rod = True, 0             # a rod chain being drawn from the first particle
    press(app, "Escape")
    assert app.pending_rod is None and not app.closing and app.message == "rod chain ended"
    press(app, "Escape")
    assert app.closing                                   # no chain: Esc closes the window


@pytest.mark.parametrize("name", ["hyperstatic_square.yaml", "tripod.yaml"])
def test_a_refused_edit_from_a_key_is_shown_in_the_panel_and_the_loop_goes_on(name, monkeypatch):
    """Up in 3D called set_load_factor outside any guard: a refusal would have closed the window."""
    app = app_for(name)
    s = app.s

    def refuse(factor):
        raise CommandError(f"load factor {factor:g} refused")
    monkeypatch.setattr(s, "set_load_factor", refuse)
    press(app, "Up")
    assert app.message == "load factor 1.1 refused"
    assert s.log[-1] == ("refused", {"message": "load factor 1.1 refused"})
    gui = FakeGui()
    app.panel(gui)
    assert "load factor 1.1 refused" in gui.lines and gui.open == 0
    press(app, "l")                                      # the next key still works
    assert s.log[-1][0] == "labels"


def test_the_panel_runs_guarded_and_closes_its_imgui_window(monkeypatch):
    """A refused edit from a panel control: the message is shown, imgui's begin has its end."""
    app = app_for("hyperstatic_square.yaml")

    def refuse(*a):
        raise CommandError("no effects today")
    monkeypatch.setattr(app.s, "set_effect", refuse)
    gui = FakeGui({"effect: gravity": True})
    loop.guarded(app, app.panel, gui)
    assert app.message == "no effects today" and gui.open == 0


def test_keys_no_table_binds_are_logged_and_change_nothing():
    app = app_for("hyperstatic_square.yaml")
    before = app.s.model
    press(app, "Left", "c")                              # a 3D turn; c outside build mode
    assert [e for e in app.s.log[-2:]] == [("key_ignored", {"key": "Left"}), ("key_ignored", {"key": "c"})]
    assert app.s.model is before


@pytest.mark.parametrize("dim, build", [(2, False), (2, True), (3, False), (3, True)])
def test_the_help_lists_every_key_of_the_modes_table(dim, build):
    app = app_for("hyperstatic_square.yaml" if dim == 2 else "tripod.yaml")
    app.build_mode = build
    table = app.key_table()
    assert table is TABLES[mode(dim, build)]
    lines = app.key_help()
    assert lines == help_lines(table) and len(lines) == len(table)
    for b, line in zip(table, lines):
        assert line.startswith(key_label(b) + ": ") and line.endswith(b.help)
        for k in b.keys:                                  # each key, as the help names it
            shown = {" ": "space", "equal": "=", "plus": "+", "minus": "-", "Prior": "PageUp",
                     "Page_Up": "PageUp", "Next": "PageDown", "Page_Down": "PageDown",
                     "BackSpace": "Backspace", "Escape": "Esc"}.get(k, k)
            assert shown in key_label(b).split(" / "), (k, line)
    assert any(line.startswith("c: ") for line in lines) == build
    assert any(line.startswith("Left: ") for line in lines) == (dim == 3)
    gui = FakeGui({"keys": True})                         # the panel's check box shows them
    app.panel(gui)
    shown = " ".join(gui.lines)
    assert all(b.help in shown for b in table)
    assert app.show_keys


def test_plus_minus_zoom_about_the_canvas_centre_and_h_refits_in_2d():
    app = app_for("hyperstatic_square.yaml")
    c0 = app.camera
    centre = np.array([app.cw / 2, app.H / 2])
    w = np.array([(centre[0] - c0.ox) / c0.scale, (c0.oy - centre[1]) / c0.scale])   # the world point there
    press(app, "+")
    assert app.camera.scale == pytest.approx(1.25 * c0.scale)
    assert np.allclose(app.camera.px(w), centre)
    press(app, "-", "-")
    assert app.camera.scale == pytest.approx(c0.scale / 1.25)
    press(app, "h")
    assert app.camera == c0


def test_mouse_through_the_loop_builds_and_ends_a_chain_in_2d_and_pans_in_3d():
    app = app_for("hyperstatic_square.yaml")
    s = app.s
    press(app, "b")
    x, y = 300 / app.W, 1 - 650 / app.H                  # empty canvas below the square
    press(app, "LMB", cursor=(x, y))
    assert s.model.n_particles == 5 and app.pending_rod is None
    D = app.layout_record()["particles"]["D"]
    press(app, "LMB", cursor=(D[0] / app.W, 1 - D[1] / app.H))
    assert app.pending_rod == 3
    press(app, "RMB")
    assert app.pending_rod is None and s.log[-1] == ("chain_end", {})
    a3 = app_for("tripod.yaml")
    t0 = a3.cam.target.copy()
    loop.handle_events(a3, FakeWindow([{"press": ["LMB"], "held": ["LMB", "Shift"], "cursor": (20 / 1280, 1 - 700 / 720)}]))
    loop.handle_events(a3, FakeWindow([{"held": ["LMB"], "cursor": (60 / 1280, 1 - 700 / 720)}]))
    loop.handle_events(a3, FakeWindow([{"release": ["LMB"], "cursor": (60 / 1280, 1 - 700 / 720)}]))
    assert a3.drag is None and not np.allclose(a3.cam.target, t0)          # shift + drag panned
    assert a3.s.log[-1][0] == "camera"


FPS_LINE = re.compile(r"^fpm view: \d+ frames in [\d.]+ s, [\d.]+ fps \(median frame [\d.]+ ms: "
                      r"simulation [\d.]+ ms, drawing [\d.]+ ms\)$")


@pytest.mark.parametrize("name", ["hyperstatic_square.yaml", "tripod.yaml"])
def test_the_loop_runs_the_window_in_2d_and_3d_until_esc(name, tmp_path):
    """The whole loop on the fake window: space runs the live simulation (simulated time
    advances), Esc closes after that frame (the frames scripted after it are never shown), the
    screenshot is saved from the last frame, the log has the layout, ready, run and exit
    records, and the fps line of docs/user-guide.md is left in app.summary."""
    import json
    app = app_for(name)
    app.log_path = str(tmp_path / "events.jsonl")
    frames = [{}, {"press": [" "]}] + [{}] * 6 + [{"press": ["Escape"]}] + [{}] * 5
    w = FakeWindow(frames)
    loop.run(app, w, screenshot=str(tmp_path / "shot.png"))
    assert w.shown == 9 and w.saved == [str(tmp_path / "shot.png")]
    assert app.s.running and app.s.sim.t > 0
    assert w.gui.open == 0 and w.canvas.calls                   # panel closed each frame; drawn
    events = [json.loads(line)["event"] for line in open(app.log_path)]
    assert events[0] == "layout" and "ready" in events and "run" in events and events[-1] == "exit"
    assert FPS_LINE.match(app.summary), app.summary


def test_the_loop_draws_a_frame_whose_check_finds_a_mechanism(tmp_path):
    """A beam drawn from a truss joint to a new particle leaves a mechanism (the beam and the
    joint turn together); the paused window draws its mode as arrows. A frame's mode has three
    numbers a joint, [ux, uy, θ]: the drawing unpacked two and closed the window (found under
    Xvfb)."""
    app = app_for("hyperstatic_square.yaml")
    s = app.s
    app.build_mode, app.member = True, "beam"
    e = s.add_particle([2.5, 0.75])
    s.add_rod(s.model.particle_ids.index("B"), e, kind="beam")
    w = FakeWindow([{}, {}, {}, {"press": ["Escape"]}])
    loop.run(app, w, screenshot=str(tmp_path / "shot.png"))
    assert w.shown == 4 and app.mon.check[1] and len(app.mon.check[1][0][2]["B"]) == 3
    assert "mech" in app.prims.pool                       # the arrows were drawn


def test_a_paused_window_starts_its_runs_watch_at_the_first_input_from_where_the_run_stood():
    """The run monitor's watch and energy baseline (prime and measure kernels) wait, while the
    window is paused and untouched, for the first input or the run starting; then they start
    from the state the run stood in, before that input's action: a step taken with `s` is the
    watch's first step, as when the watch was made at the first frame."""
    app = app_for("hyperstatic_square.yaml")
    e0 = app.s.sim.measure()
    w = FakeWindow([{}, {}, {}])
    loop.run(app, w)
    assert app.mon.watch is None and app.s.sim.t == 0.0           # drawn, nothing else built
    w = FakeWindow([{"press": ["s"]}, {}])
    loop.run(app, w)
    assert app.s.sim.t > 0.0                                       # the step was taken
    assert app.mon.watch is not None and app.mon.watch.time == 0.0   # ... after the watch began
    assert app.mon.base_e == e0
    w = FakeWindow([{"press": [" "]}] + [{}] * 4)
    loop.run(app, w)
    assert app.s.running and app.mon.watch.done > 0               # the run goes on under it
