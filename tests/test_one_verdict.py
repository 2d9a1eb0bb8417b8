"""One verdict everywhere (docs/numerics.md, "One verdict"): the window's live run, stepped frame
by frame at whatever pace the clock gives, ends with the status and the simulated time that
`fpm run` reports for the same scene: a run to equilibrium, a collapse and a divergence."""
import copy
import math

import pytest
import yaml

from engine.run import stability
from engine.session.commands import Session
from engine.model.effects import infer_effects
from engine.model.model import build_model
from engine.run.runner import make_simulation, run, settings_for
from engine.model.scene import parse_scene
from tests.conftest import SCENES


def scene_doc(name):
    with open(f"{SCENES}/{name}") as f:
        return yaml.safe_load(f)


def diverging_doc():
    """The two-bar truss at a fixed dt of 1.2 × its stable limit."""
    doc = scene_doc("two_bar.yaml")
    model = build_model(parse_scene(copy.deepcopy(doc), "two_bar.yaml"))
    limit = stability.critical_dt(model, infer_effects(model, None)).dt
    doc["simulation"]["dt"] = 1.2 * limit
    doc["simulation"].pop("stop", None)
    return doc


CASES = {"equilibrium": lambda: scene_doc("two_bar.yaml"),
         "collapsed": lambda: scene_doc("hard/mechanism_after_yield.yaml"),
         "diverged": diverging_doc}


def window_verdict(scene, frame_dt):
    """Drive the window's run monitor (no window) until its run ends; (status, time, line)."""
    from render.window.state import RunMonitor
    session = Session.for_scene(scene)
    mon = RunMonitor(session)
    session.running = True
    for _ in range(200_000):
        mon.advance(frame_dt)
        if mon.first is not None:      # the first verdict (after equilibrium the live run goes on)
            break
    status, t = mon.first
    assert mon.status == status or status in ("equilibrium", "completed")
    return status, t, mon.closing_line()


@pytest.mark.parametrize("expected", list(CASES))
def test_the_window_ends_as_fpm_run_does(expected):
    doc = CASES[expected]()
    scene = parse_scene(copy.deepcopy(doc), "case.yaml")
    model = build_model(scene)
    st = settings_for(scene, model)
    out = run(make_simulation(model, st), st)
    assert out.status == expected, out.message
    for frame_dt in (1 / 60, 0.1):           # a fast and a slow machine's frames
        status, t, line = window_verdict(parse_scene(copy.deepcopy(doc), "case.yaml"), frame_dt)
        assert (status, t) == (out.status, out.time), (frame_dt, status, t, out.status, out.time)
        assert line == f"status {out.status} at t = {out.time:.6g} s"
    assert math.isfinite(out.time)


def test_an_unfinished_run_says_running():
    from render.window.state import RunMonitor
    session = Session.for_scene(parse_scene(scene_doc("hyperstatic_lesson.yaml"), "l.yaml"))
    mon = RunMonitor(session)
    session.running = True
    for _ in range(3):
        mon.advance(1 / 60)
    assert mon.status == "" and mon.closing_line() == f"status running at t = {session.sim.t:.6g} s"


@pytest.mark.parametrize("chunk", [1, 7, 333, 4096])
def test_a_divergence_is_placed_at_one_step_whoever_notices_it(chunk):
    """The watch driven as a window under load drives it: pieces of `chunk` steps between its
    stops and a finiteness guard after each (a frame), never the run's own grid of checks only.
    Wherever the blow-up is noticed, the replay covers the grid's interval, so the located step
    and time are `fpm run`'s (with the replay over the noticed span instead, a loaded window
    reported t = 0.000631 s where fpm run reports 0.00189 s: the energy check is not monotonic
    across the blow-up's oscillation, and bisection found another crossing)."""
    from engine.run.watch import RunWatch
    doc = CASES["diverged"]()
    scene = parse_scene(copy.deepcopy(doc), "case.yaml")
    model = build_model(scene)
    st = settings_for(scene, model)
    out = run(make_simulation(model, st), st)
    assert out.status == "diverged"
    st = settings_for(scene, model)
    w = RunWatch(make_simulation(model, st), st)
    for _ in range(1_000_000):
        if w.ended:
            break
        stop = w.next_stop()
        k = w.sim.advance(min(chunk, stop - w.done))
        w.stepped(k)
        if w.done == stop:
            w.at_stop()
        w.guard()
    assert (w.status, w.time) == (out.status, out.time)


def test_the_panel_keeps_the_verdict_as_the_run_goes_on():
    """A run that completed its duration goes on live; the watch judges again at later stops,
    and the panel's note followed them ("completed at t = 3 s" of a 1 s scene). It states the
    first verdict, as the closing line does."""
    from render.window.state import RunMonitor
    doc = scene_doc("two_bar.yaml")
    doc["simulation"].pop("stop", None)
    doc["simulation"]["duration"] = 0.05
    session = Session.for_scene(parse_scene(doc, "d.yaml"))
    mon = RunMonitor(session)
    session.running = True
    while mon.first is None:
        mon.advance(1 / 60)
    status, t = mon.first
    assert status == "completed"
    for _ in range(120):                     # two seconds more of live run
        mon.advance(1 / 60)
    assert session.sim.t > 10 * t
    assert mon.note == f"completed at t = {t:.4g} s (the scene's duration; running on)"
    assert mon.closing_line() == f"status completed at t = {t:.6g} s"
