"""The one event loop of the 2D and 3D windows (`fpm view`).

Each frame: the GGUI events (a key is looked up in the window's key table for its mode,
render/window/keys.py, and its action run; mouse presses, drags and releases go to the window's
click / drag handlers), then the run monitor's frame (render/window/state.py: real-time pacing,
the run watch's verdict; a collapse shows the structure at true scale), then the window draws
and the panel. Every input goes through `guarded`: an edit the session refuses
(`engine.session.commands.CommandError`) changes nothing and its message is shown in the panel
and logged as `refused`, whichever window and whichever key or click it came from.

The loop reads only what GGUI's `ti.ui.Window` offers (running, get_events, get_cursor_pos,
is_pressed, get_gui, save_image, show), so a test drives it with a fake window object.
"""
from __future__ import annotations

import time

import numpy as np

from engine.session.commands import CommandError
from render.frame import can_touch, live_contact_scale
from render.window.keys import lookup

# GGUI's names (ti.ui.LMB, ti.ui.RMB, ti.ui.SHIFT, ti.ui.PRESS, ti.ui.RELEASE are these strings)
LMB, RMB, SHIFT, PRESS, RELEASE = "LMB", "RMB", "Shift", "Press", "Release"


def guarded(app, action, *args, **kwargs):
    """Run one input's action; a refused edit becomes the panel's message and a log entry. A
    rebase of the run monitor that a paused frame put off (render/window/state.py
    `RunMonitor.advance`) is done first, from the state the run stands in."""
    mon = getattr(app, "mon", None)
    if mon is not None:
        mon.settle()
    return _guarded(app, action, *args, **kwargs)


def _guarded(app, action, *args, **kwargs):
    """`guarded` without the monitor's settling (the panel, every frame: its widgets that change
    the run are edits, which start a new run anyway, or the keys' actions, through `guarded`)."""
    try:
        return action(*args, **kwargs)
    except CommandError as e:
        app.message = str(e)
        app.s.log.append(("refused", {"message": str(e)}))
        return None


def press_key(app, key):
    """The action bound to `key` in the window's table for its mode, run guarded; returns the
    action's name, or None (logged as `key_ignored`) for a key the mode does not bind."""
    b = lookup(app.key_table(), key)
    if b is None:
        app.s.log.append(("key_ignored", {"key": str(key)}))
        return None
    guarded(app, getattr(app, "do_" + b.action))
    return b.action


def handle_events(app, window):
    """One frame's input: presses (mouse buttons, keys), releases, the cursor, a drag."""
    for e in window.get_events(PRESS):
        if e.key == LMB:
            app.on_click(window.get_cursor_pos(), pan=window.is_pressed(SHIFT))
        elif e.key == RMB:
            app.on_right_click(window.get_cursor_pos())
        else:
            press_key(app, e.key)
    for e in window.get_events(RELEASE):
        if e.key in (LMB, RMB):
            app.end_drag()
    cur = window.get_cursor_pos()
    app.cursor = None if app.in_panel(cur) else (cur[0] * app.W, (1 - cur[1]) * app.H)
    if window.is_pressed(LMB) or window.is_pressed(RMB):
        app.on_drag(cur)


def advance(app, frame_dt):
    """The live run's frame, alike in 2D and 3D: the monitor steps it (while running) and
    stops at the watch's verdict; a collapse resets the displacement magnification to 1, a free
    body coming near the structure lowers it (render/frame.py `live_contact_scale`)."""
    mon = app.mon
    steps = mon.advance(frame_dt)
    if mon.collapsed_now:                 # magnified displacements of a mechanism leave the screen
        mon.collapsed_now = False
        if app.view.scale != 1.0:
            app.view.scale = 1.0
            app.message = "displacement scale set to 1 to show the collapse as it is"
    if app.view.scale > 1.0 and can_touch(app.s.model):
        k, msg = live_contact_scale(app.s.model, app.view.scale, app.s.state().x)
        if msg:
            app.view.scale, app.message = k, msg
    return steps


TIMING = ("frame", "simulation", "geometry", "text", "panel", "present")


def run(app, window, exit_after=None, screenshot=None):
    """Run the window until it closes (Esc, the window's close button) or `exit_after` seconds
    after the first frame; `screenshot`: the last frame (drawing and panel) saved as a PNG.
    Leaves `app.summary` (the fps line of docs/user-guide.md) and `app.detail`."""
    app.open(window)
    gui = window.get_gui()
    app.write_log({"event": "layout", **app.layout_record()})
    app.closing = False
    t_start = last = time.perf_counter()
    frames = 0
    while window.running:
        t_frame = time.perf_counter()
        frame_dt, last = t_frame - last, t_frame
        handle_events(app, window)
        t0 = time.perf_counter()
        advance(app, frame_dt if frames else 0.0)
        t1 = time.perf_counter()
        geo_ms, text_ms = app.draw(t1)
        t2 = time.perf_counter()
        _guarded(app, app.panel, gui)
        t3 = time.perf_counter()
        last_frame = app.closing or (exit_after is not None and frames > 0 and t3 - t_start > exit_after)
        if app.shot_path:                  # `p` in 3D: the window as drawn (in 2D: saved at once)
            window.save_image(app.shot_path)
            app.s.log.append(("screenshot", {"path": app.shot_path.rsplit("/", 1)[-1]}))
            app.shot_path = None
        if last_frame and screenshot:
            window.save_image(screenshot)  # the real window: drawing + imgui panel
        window.show()
        t4 = time.perf_counter()
        frames += 1
        if frames == 1:                    # the first frame compiles kernels: not counted
            t_start = time.perf_counter()
            app.s.log.append(("ready", {"first_frame_ms": round(1e3 * (t4 - t_frame), 1)}))
        app.timings.append((1e3 * (t4 - t_frame), 1e3 * (t1 - t0), geo_ms, text_ms,
                            1e3 * (t3 - t2), 1e3 * (t4 - t3)))
        if len(app.s.log) > app.logged:
            app.write_log()
        if last_frame:
            break
    finish(app, max(frames - 1, 0), max(time.perf_counter() - t_start, 1e-9))


def finish(app, frames, seconds):
    """The exit record of the log and the two closing lines (`fpm view --exit-after` prints them)."""
    T = np.array(app.timings[1:] or app.timings or [(0.0,) * len(TIMING)])
    med = np.median(T, axis=0)
    app.write_log({"event": "exit", "frames": frames, "seconds": seconds, "t": app.s.sim.t,
                   "real_time_ratio": app.mon.ratio, "text_pixels": app.text.pixels if app.text else 0,
                   "median_ms": dict(zip(TIMING, map(float, med))), **app.exit_record(),
                   "layout": app.layout_record()})
    app.summary = (f"fpm view: {frames} frames in {seconds:.1f} s, {frames / seconds:.1f} fps "
                   f"(median frame {med[0]:.1f} ms: simulation {med[1]:.1f} ms, "
                   f"drawing {np.median(T[:, 2:].sum(axis=1)):.1f} ms)")
    app.detail = (f"fpm view ({app.dim}D): median per frame: geometry {med[2]:.1f} ms, text {med[3]:.1f} ms, "
                  f"panel {med[4]:.1f} ms, present {med[5]:.1f} ms; real time x{app.mon.ratio:.2f}; "
                  f"frame p90 {np.percentile(T[:, 0], 90):.0f} ms, max {T[:, 0].max():.0f} ms, "
                  f"text rebuilds {app.text_builds}, first frame {app.timings[0][0] if app.timings else 0:.0f} ms")
