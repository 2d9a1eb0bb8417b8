"""Run control: duration, `stop: equilibrium`, history, progress, divergence (SPEC §1).

The simulation advances in chunks of steps (one launch each on the fused layout). After every
chunk the ledger is checked: a non-finite state brings back the state saved at the chunk's start
(the last finite one) and stops with status `diverged`; so does a mechanical energy above ten
times the energy supplied (initial energy + external work).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import limits, stability
from .effects import infer_effects
from .model import Model, State, build_model
from .simulation import Simulation, reference_origin

ENERGY_FACTOR = 10.0     # SPEC: mechanical energy above ten times the energy supplied → diverged
STRAIN_BOUND = 0.5       # a rod stretched or squashed by half its length: a mechanism or too soft
CHUNK_SECONDS = 0.05     # wall time per chunk between checks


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
    mode: str = "dynamic"          # dynamic | static (dynamic relaxation, engine/relaxation.py)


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


def engine_report(sim) -> dict:
    """Which kernel layout ran, the loops of one step, and the kernel launches from Python."""
    return {"layout": sim.layout, "passes": list(sim.passes), "launches": dict(sim.launches)}


@limits.run_length_guard       # refuses a run of more than 1e9 steps (max_steps= raises it)
def settings_for(scene, model=None, dt=None, integrator=None, precision=None, duration=None,
                 layout="auto") -> RunSettings:
    """The run's settings: the scene's, with command-line overrides (None = keep)."""
    model = model or build_model(scene)
    effects = infer_effects(model, scene.effects)
    duration = float(duration if duration is not None else scene.duration)
    dt_req = dt if dt is not None else scene.dt
    from .check import run_warnings
    warnings = run_warnings(model)          # the structure check's mechanisms (SPEC §1, §4)
    if scene.mode == "static":
        return _with_floor(model, RunSettings(
            dt=1.0, integrator="verlet", precision=precision or scene.precision, duration=duration,
            stop_equilibrium=True, tolerance=scene.tolerance, effects=effects - {"damping"},
            layout=layout, warnings=warnings, mode="static"))
    if dt_req == "auto" or dt_req is None:
        dt_val = stability.auto_dt(model, effects, duration)
    else:
        dt_val = float(dt_req)
        w = stability.dt_warning(model, effects, dt_val, duration)
        if w:
            warnings.append(w)
    return _with_floor(model, RunSettings(dt=dt_val, integrator=integrator or scene.integrator,
                       precision=precision or scene.precision, duration=duration,
                       stop_equilibrium=scene.stop == "equilibrium", tolerance=scene.tolerance,
                       effects=effects, layout=layout, warnings=warnings))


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
    the model into instead of compiling a new one (tests of many small models)."""
    static = st.mode == "static"
    if static:
        from .relaxation import relaxation_model
        engine_model = relaxation_model(model)
    else:
        engine_model = model
    if reuse is not None:
        sim = reuse
        sim.dt = st.dt
        sim.upload_model(engine_model)
        sim.set_state(engine_model.state())
        sim.reset_ledgers()
    else:
        sim = Simulation(engine_model, effects=st.effects, integrator=st.integrator,
                         precision=st.precision, dt=st.dt, stop_equilibrium=st.stop_equilibrium,
                         layout=st.layout, capacity=capacity, static=static)
    threshold, floor = equilibrium_threshold(model, st, sim.origin)
    sim.set_equilibrium_threshold(threshold)
    if static:
        from .relaxation import increment_thresholds
        sim.increment_plan = increment_thresholds(model, st, floor)
    return sim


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


def probe_header(probes):
    cols = ["time"]
    for p in probes:
        if p["kind"] == "node":
            cols += [f"{p['id']}.{p['quantity']}.x", f"{p['id']}.{p['quantity']}.y"]
        else:
            cols.append(f"{p['id']}.{p['quantity']}")
    return cols


def probe_row(model, state, derived, probes):
    row = [state.t]
    for p in probes:
        i, q = p["index"], p["quantity"]
        if p["kind"] == "node":
            val = {"displacement": state.x[i] - model.x0[i], "position": state.x[i],
                   "velocity": state.v[i], "reaction": derived["reaction"][i]}[q]
            row += [float(val[0]), float(val[1])]
        else:
            a, b = model.rod_nodes[i]
            L = float(np.hypot(*(state.x[b] - state.x[a])))
            eps = (L - model.rest_length[i]) / model.rest_length[i]
            row.append({"force": float(derived["rod_force"][i]), "strain": eps,
                        "plastic_strain": float(state.eps_p[i]), "length": L}[q])
    return row


def run(sim: Simulation, st: RunSettings, probes=(), history_every=0, progress=None,
        frame_every=0, on_frame=None) -> Outcome:
    """Advance `sim` for the settings' duration (or to equilibrium / divergence). `on_frame(sim)`
    is called at t = 0 and every `frame_every` steps (animations)."""
    model = sim.model
    total = max(1, math.ceil(st.duration / st.dt * (1 - 1e-12)))
    t_start = time.perf_counter()
    sim.prime()
    e0 = sim.measure()
    energy0 = e0["kinetic"] + e0["strain"]
    history, header = [], probe_header(probes) if probes else []

    def record():
        sim.refresh()
        history.append(probe_row(model, sim.get_state(), sim.derived(), probes))

    if probes:
        record()
    if on_frame:
        on_frame(sim)
    if st.mode == "static":
        from .relaxation import run_static
        if probes:
            header[0] = "load_factor"  # static mode: one row per load increment, λ = 0 first

            def on_increment(lam):
                record()
                history[-1][0] = lam
        plan = getattr(sim, "increment_plan", None)     # set by make_simulation
        if plan is None:
            from .relaxation import increment_thresholds, physical_model
            plan = increment_thresholds(physical_model(model), st,
                                        roundoff_force(model, st.precision, sim.origin, True))
        status, message, done = run_static(sim, st, plan, STRAIN_BOUND, progress,
                                           on_increment if probes else None)
        sim.refresh()
        return Outcome(status=status, message=message, steps=done, time=sim.t,
                       wall_seconds=time.perf_counter() - t_start, state=sim.get_state(),
                       energy=sim.measure(), derived=sim.derived(), history=history,
                       history_header=header, engine=engine_report(sim))
    done, chunk = 0, 16
    status, message = "completed", ""
    from .collapse import CollapseWatch
    watch = CollapseWatch(model, total, sim.steps_taken)     # status `collapsed` (SPEC §1)
    last_report = 0.0
    while done < total:
        n = min(chunk, total - done, watch.steps_to_next(done))
        if probes:
            n = min(n, history_every - done % history_every)
        if on_frame:
            n = min(n, frame_every - done % frame_every)
        saved = sim.get_state()
        t0 = time.perf_counter()
        took = sim.advance(n)
        wall = time.perf_counter() - t0
        done += took
        e = sim.measure()
        mech = e["kinetic"] + e["strain"]
        supplied = energy0 + e["work_loads"] - e["gravity_potential"]
        finite = all(math.isfinite(v) for v in (mech, e["max_displacement"], supplied))
        if not finite:
            sim.set_state(saved)
            done -= took
            status = "diverged"
            message = stability.diagnose(model, st.effects, st.dt, st.integrator, None,
                                         f"the state became non-finite near t = {sim.t + took * st.dt:.4g} s")
            break
        if mech > ENERGY_FACTOR * max(supplied, 0.0) + 1e-12:
            status = "diverged"
            message = stability.diagnose(model, st.effects, st.dt, st.integrator, sim.get_state(),
                                         f"mechanical energy {mech:.3g} J exceeds {ENERGY_FACTOR:g}× the "
                                         f"energy supplied ({supplied:.3g} J) at t = {sim.t:.4g} s")
            break
        if watch.update(sim, e):
            status, message = "collapsed", watch.message
            if on_frame:
                on_frame(sim)
            break
        if e["max_strain"] > STRAIN_BOUND:
            status = "diverged"
            message = stability.diagnose(model, st.effects, st.dt, st.integrator, sim.get_state(),
                                         f"a rod's strain reached {e['max_strain']:.2g} (bound {STRAIN_BOUND:g}) "
                                         f"at t = {sim.t:.4g} s", strain_bound=True)
            break
        if probes and done % history_every == 0:
            record()
        if on_frame and (done % frame_every == 0 or done == total):
            on_frame(sim)
        if sim.reached_equilibrium:
            status = "equilibrium"
            break
        if wall < CHUNK_SECONDS / 2 and chunk < 1 << 20:
            chunk *= 2
        elif wall > CHUNK_SECONDS * 2 and chunk > 1:
            chunk //= 2
        if progress and time.perf_counter() - last_report > 0.2:
            progress(done / total, sim.t)
            last_report = time.perf_counter()
    if progress:
        progress(1.0, sim.t)
    sim.refresh()
    energy = sim.measure()
    return Outcome(status=status, message=message, steps=done, time=sim.t,
                   wall_seconds=time.perf_counter() - t_start, state=sim.get_state(),
                   energy=energy, derived=sim.derived(), history=history, history_header=header,
                   engine=engine_report(sim))
