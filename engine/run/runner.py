"""Run control: duration, `stop: equilibrium`, history, progress (docs/numerics.md).

The steps run in chunks whose ends are fixed by the scene and the options, never by the clock:
the stops of the run's watch (engine/run/watch.py: a check every `check_every(model)` steps, sized
so that a check costs at most ~2.5% of the steps between, the collapse watch's grid, the end),
every animation frame; a history row stops the steps too, but checks nothing (so `--history`
changes no result). A chunk is one launch on the fused layout (`max_chunk` splits it further:
the results do not change by a bit). The verdict at each stop — diverged, collapsed,
equilibrium, completed — is the watch's, the same one the window uses. Progress is shown
between launches, by the clock, and changes nothing else.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from engine.model import limits
from engine.run import stability
from engine.model.effects import infer_effects
from engine.model.model import Model, State, build_model, row_norm
from engine.model.scene import Ctx
from engine.core.simulation import Simulation, reference_origin
from engine.run.watch import STRAIN_BOUND, RunWatch, check_every, energy_scale, total_steps  # noqa: F401

LAUNCH_MAX = 1 << 16     # steps per launch at most (an interrupt or progress waits for a launch)
PROGRESS_SECONDS = 0.2   # progress display interval (wall clock; it changes nothing else)


@dataclass
class RunSettings:
    dt: float
    integrator: str
    precision: str
    duration: float
    stop_equilibrium: bool
    tolerance: float
    effects: frozenset
    layout: str = "auto"
    warnings: list = field(default_factory=list)
    mode: str = "dynamic"          # dynamic | static (dynamic relaxation, engine/run/relaxation.py)
    dt_auto: bool = False          # dt: auto (then it follows the geometry: stability.GeometryWatch)


@dataclass
class Outcome:
    status: str                 # completed | equilibrium | collapsed | diverged
    message: str
    steps: int
    time: float
    wall_seconds: float
    state: State
    energy: dict
    derived: dict
    history: list               # rows: [t, probe values...]
    history_header: list
    engine: dict = None         # the kernel layout that ran, its loops and kernel launches
    warnings: list = field(default_factory=list)   # found while running (dt lowered, not at rest)
    dt: float = None            # the step the run ended with, where the geometry lowered it


def engine_report(sim) -> dict:
    """Which kernel layout ran and the loops of one step. Not the kernel launches
    (`sim.launches`): they count chunks, and a result must not depend on the chunking."""
    return {"layout": sim.layout, "passes": list(sim.passes)}


def run_length_guard(settings_for):
    """Wrap `runner.settings_for`: every caller (run, render, lesson, check, influence, tests) gets
    the run-length guard, and a `max_steps=None` keyword to raise its bound."""
    @functools.wraps(settings_for)
    def guarded(scene, *args, max_steps=None, **kwargs):
        st = settings_for(scene, *args, **kwargs)
        limits.check_run_length(Ctx(getattr(scene, "path", None)).fail, st.dt, st.duration, max_steps)
        return st
    return guarded


@run_length_guard       # refuses a run of more than 1e9 steps (max_steps= raises it)
def settings_for(scene, model=None, dt=None, integrator=None, precision=None, duration=None,
                 layout="auto") -> RunSettings:
    """The run's settings: the scene's, with command-line overrides (None = keep)."""
    model = model or build_model(scene)
    effects = infer_effects(model, scene.effects)
    duration = float(duration if duration is not None else scene.duration)
    dt_req = dt if dt is not None else scene.dt
    from engine.analysis.check import run_warnings
    warnings = run_warnings(model)          # the structure check's mechanisms (docs/numerics.md, docs/files.md)
    if scene.mode == "static":
        return _with_floor(model, RunSettings(
            dt=1.0, integrator="verlet", precision=precision or scene.precision, duration=duration,
            stop_equilibrium=True, tolerance=scene.tolerance, effects=effects - {"damping"},
            layout=layout, warnings=warnings, mode="static"))
    integrator = integrator or scene.integrator
    if dt_req == "auto" or dt_req is None:
        try:
            dt_val = stability.auto_dt(model, effects, duration, integrator)
        except stability.NoStableStep as e:     # refused before it starts: exit 2, one line
            Ctx(getattr(scene, "path", None)).fail("simulation.integrator", str(e))
    else:
        dt_val = float(dt_req)
        w = stability.dt_warning(model, effects, dt_val, duration, integrator)
        if w:
            warnings.append(w)
    return _with_floor(model, RunSettings(dt=dt_val, integrator=integrator,
                       precision=precision or scene.precision, duration=duration,
                       stop_equilibrium=scene.stop == "equilibrium", tolerance=scene.tolerance,
                       effects=effects, layout=layout, warnings=warnings,
                       dt_auto=dt_req == "auto" or dt_req is None))


def _with_floor(model, st):
    """The settings with the round-off floor's warning, if any, among their warnings from the
    start (`fpm run` prints those before it runs)."""
    equilibrium_threshold(model, st, reference_origin(model.x0))
    return st


def equilibrium_threshold(model, st, origin):
    """(threshold, floor) [N] of the equilibrium stop: tolerance × the load scale of the physical
    model, raised to the round-off floor with a warning naming it (once) when under it."""
    scale = model.load_scale()         # the physical model's: its weight, not the relaxation's
    threshold = st.tolerance * (scale if scale > 0 else 1.0)
    floor = roundoff_force(model, st.precision, origin, st.mode == "static")
    if st.stop_equilibrium and floor > threshold:
        w = (f"{st.precision}: the equilibrium residual cannot fall below its round-off floor "
             f"{floor:.3g} N (tolerance × load = {threshold:.3g} N); using the floor")
        if w not in st.warnings:
            st.warnings.append(w)
        threshold = floor
    return threshold, floor


def make_simulation(model: Model, st: RunSettings, capacity=None, reuse=None) -> Simulation:
    """The simulation of `model` under the settings, its equilibrium threshold set. `reuse`: a
    simulation compiled for the same settings (effects, layout, precision, capacity) to upload
    the model into instead of compiling a new one (tests of many small models). Neither given:
    `pool.acquire` (a kept simulation of the same options, re-filled: the same results)."""
    require_engine_dim(model)
    static = st.mode == "static"
    if static:
        from engine.run.relaxation import relaxation_model
        engine_model = relaxation_model(model)
    else:
        engine_model = model
    if reuse is not None:
        sim = reuse
        sim.dt = st.dt
        sim.upload_model(engine_model)
        sim.set_state(engine_model.state())
        sim.reset_ledgers()
    elif capacity is not None:
        sim = Simulation(engine_model, effects=st.effects, integrator=st.integrator,
                         precision=st.precision, dt=st.dt, stop_equilibrium=st.stop_equilibrium,
                         layout=st.layout, capacity=capacity, static=static)
    else:       # a kept, compiled simulation re-filled when one fits (engine/core/pool.py)
        from engine.core import pool
        sim = pool.acquire(engine_model, effects=st.effects, integrator=st.integrator,
                           precision=st.precision, dt=st.dt, stop_equilibrium=st.stop_equilibrium,
                           layout=st.layout, static=static)
    threshold, floor = equilibrium_threshold(model, st, sim.origin)
    sim.set_equilibrium_threshold(threshold)
    if static:
        from engine.run.relaxation import increment_thresholds
        sim.increment_plan = increment_thresholds(model, st, floor)
    return sim


ENGINE_DIMS = (2, 3)    # the vector widths the time-stepping engine runs (the plan's dim)


def require_engine_dim(model):
    """A 3D model cannot be stepped until the engine's vector width follows `model.dim`: refuse
    it here, where the Simulation is built, with one line (exit 2 through the CLI)."""
    dim = getattr(model, "dim", 2)
    if dim not in ENGINE_DIMS:
        from engine.model.scene import SceneError
        raise SceneError(f"{model.name}: dimension: {dim}: the time-stepping engine runs only "
                         f"{' or '.join(f'{d}D' for d in ENGINE_DIMS)} scenes so far; "
                         "'fpm check' takes this scene")


def roundoff_force(model, precision, origin=None, static=False) -> float:
    """The residual [N] the equilibrium stop cannot count on going below, from one ulp of
    position, eps·|x| (|x| the largest coordinate in the engine's frame, relative to `origin`,
    Simulation.origin). Dynamic: 1.5·eps·|x|·max EA/L0 (the residual freezes there; measured
    ≤ 0.75 of it on the 10 of 12 random trusses that froze within 3e5 steps). Static mode: its kinetic damping keeps a limit cycle of a
    few ulps, measured up to 1.31·eps·|x|·max S_i (S_i = Σ EA/L0 at a node with a free
    component) on 30 random trusses in f64 (0.9 in f32); the floor is twice that."""
    if model.n_rods == 0:
        return 0.0
    eps = float(np.finfo(np.float64 if precision == "f64" else np.float32).eps)
    x = model.x0 if origin is None else model.x0 - origin
    xmax = float(np.abs(x).max()) or 1.0
    if not static:
        return 1.5 * eps * float((model.EA * xmax / model.rest_length).max())
    k = model.EA / model.rest_length
    S = np.zeros(model.n_particles)
    for e in (0, 1):
        np.add.at(S, model.rod_nodes[:, e], k)
    free = ~model.support.all(axis=1)
    return 2.0 * eps * xmax * float(S[free].max() if free.any() else S.max())


def probe_header(probes, dim=2):
    cols = ["time"]
    for p in probes:
        if p["kind"] == "node":
            cols += [f"{p['id']}.{p['quantity']}.{a}" for a in "xyz"[:dim]]
        else:
            cols.append(f"{p['id']}.{p['quantity']}")
    return cols


def probe_value(model, state, derived, kind, i, q) -> np.ndarray:
    """One probe's value: a particle's quantity q as (x, y) or (x, y, z) (kind "node"), or rod
    i's force, strain, plastic strain or length as one number."""
    if kind == "node":
        return np.asarray({"displacement": state.x[i] - model.x0[i], "position": state.x[i],
                           "velocity": state.v[i], "reaction": derived["reaction"][i]}[q], float)
    a, b = model.rod_nodes[i]
    L = float(row_norm((state.x[b] - state.x[a])[None])[0])
    eps = (L - model.rest_length[i]) / model.rest_length[i]
    return np.array([{"force": float(derived["rod_force"][i]), "strain": eps,
                      "plastic_strain": float(state.eps_p[i]), "length": L}[q]])


def probe_row(model, state, derived, probes):
    row = [state.t]
    for p in probes:
        row += [float(v) for v in probe_value(model, state, derived, p["kind"], p["index"], p["quantity"])]
    return row


def run(sim: Simulation, st: RunSettings, probes=(), history_every=0, progress=None,
        frame_every=0, on_frame=None, max_chunk=None) -> Outcome:
    """Advance `sim` for the settings' duration (or to equilibrium / divergence). `on_frame(sim)`
    is called at t = 0 and every `frame_every` steps (animations). `max_chunk` caps the steps
    per launch (tests: the results must not depend on it)."""
    model = sim.model
    t_start = time.perf_counter()
    sim.prime()
    history, header = [], probe_header(probes, getattr(model, "dim", 2)) if probes else []

    def record():
        sim.refresh()
        history.append(probe_row(model, sim.get_state(), sim.derived(), probes))

    if probes:
        record()
    if on_frame:
        on_frame(sim)
    if st.mode == "static":
        from engine.run.relaxation import run_static
        if probes:
            header[0] = "load_factor"  # static mode: one row per load increment, λ = 0 first

            def on_increment(lam):
                record()
                history[-1][0] = lam
        plan = getattr(sim, "increment_plan", None)     # set by make_simulation
        if plan is None:
            from engine.run.relaxation import increment_thresholds, physical_model
            plan = increment_thresholds(physical_model(model), st,
                                        roundoff_force(model, st.precision, sim.origin, True))
        status, message, done = run_static(sim, st, plan, STRAIN_BOUND, progress,
                                           on_increment if probes else None)
        sim.refresh()
        return Outcome(status=status, message=message, steps=done, time=sim.t,
                       wall_seconds=time.perf_counter() - t_start, state=sim.get_state(),
                       energy=sim.measure(), derived=sim.derived(), history=history,
                       history_header=header, engine=engine_report(sim))
    watch = RunWatch(sim, st)        # the stops and the verdict (engine/run/watch.py)
    piece = max(1, min(int(max_chunk or LAUNCH_MAX), LAUNCH_MAX))
    history_every = history_every if probes else 0
    frame_every = frame_every if on_frame else 0
    last_report = time.perf_counter()
    while not watch.ended:
        stop = watch.next_stop(history_every, frame_every)
        while watch.done < stop and not sim.reached_equilibrium:
            watch.stepped(sim.advance(min(piece, stop - watch.done)))
            if progress and time.perf_counter() - last_report > PROGRESS_SECONDS:
                progress(watch.done / watch.total, sim.t)
                last_report = time.perf_counter()
        watch.at_stop(drawing=bool(frame_every))
        done = watch.done
        if watch.status == "collapsed":
            if frame_every:
                on_frame(sim)
            break
        if watch.status == "diverged":
            history = [row for row in history if row[0] <= watch.kept_time]
            break
        if history_every and done % history_every == 0:
            record()
        if frame_every and (done % frame_every == 0 or done == watch.total):
            on_frame(sim)
    if progress:
        progress(1.0, sim.t)
    sim.refresh()
    energy = sim.measure()
    energy["initial"] = watch.ledger.energy0   # kinetic + strain at the start (the ledger's balance)
    return Outcome(status=watch.status, message=watch.message, steps=watch.done, time=sim.t,
                   wall_seconds=time.perf_counter() - t_start, state=sim.get_state(),
                   energy=energy, derived=sim.derived(), history=history, history_header=header,
                   engine=engine_report(sim), warnings=list(watch.warnings), dt=watch.dt)
