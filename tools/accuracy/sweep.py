"""Run a problem over integrators × precisions × a dt ladder and time the steps honestly.

One engine (`Simulation`) is built per integrator × precision and reused for every problem and
dt of the sweep (`upload_model`, `dt` set between runs), so kernels compile once per
configuration; a warm-up run on each problem compiles and primes every kernel a run uses.

Each row is one run of `engine.run.runner.run` (its steps, its status, the quantity at its end).
Its wall time is steps × the time per step, and the time per step is the minimum over
BLOCK_REPEATS blocks of at least BLOCK_SECONDS of the same engine on the same problem
(`step_time`): a single short run on a shared machine is mostly noise, while the cost of a
step does not depend on dt. The run's own wall time (one run, with the run loop's fixed cost of reading back the
state) is kept as `run_wall_s`.
"""
from __future__ import annotations

import math
import time

import numpy as np

from engine.model.scene import INTEGRATORS   # the loader's names: taylor2, verlet, euler
from tools.accuracy.problems import rel_error

PRECISIONS = ("f64", "f32")
BLOCK_SECONDS = 0.005     # a timed block of steps lasts at least this long [s] ...
BLOCK_REPEATS = 7         # ... and the time per step is the minimum over this many blocks (short
#                           blocks on a busy host: some run without being preempted)
MAX_STRETCHES = 40        # stretches of steps per block (short ones when the runs were short)


def _settings(problem, sim, dt, duration=None):
    from engine.run.runner import RunSettings
    return RunSettings(dt=dt, integrator=sim.integrator_name, precision=sim.precision,
                       duration=problem.duration if duration is None else duration,
                       stop_equilibrium=problem.stop_equilibrium, tolerance=problem.tolerance,
                       effects=sim.effects)


class Engines:
    """One simulation per (integrator, precision), sized for every problem given."""

    def __init__(self, problems, effects=None, layout="auto"):
        self.problems = problems
        self.effects = effects or frozenset().union(*(p.effects for p in problems))
        self.layout = layout
        m = [p.model for p in problems]
        self.capacity = {"particles": max(x.n_particles for x in m), "rods": max(x.n_rods for x in m),
                         "loads": max(x.n_loads for x in m), "schedule": max(len(x.sched_t) for x in m)}
        self.stop = any(p.stop_equilibrium for p in problems)
        self.sims = {}
        self.loaded = {}

    def get(self, integrator, precision, problem):
        from engine.run.runner import RunSettings, make_simulation
        key = (integrator, precision)
        if key not in self.sims:
            st = RunSettings(dt=problem.limit * 0.5, integrator=integrator, precision=precision,
                             duration=problem.duration, stop_equilibrium=self.stop, tolerance=0.0,
                             effects=self.effects, layout=self.layout)
            self.sims[key] = make_simulation(problem.model, st, capacity=self.capacity)
            self.loaded[key] = None
        sim = self.sims[key]
        if self.loaded[key] is not problem:
            sim.upload_model(problem.model)
            self.loaded[key] = problem
            sim.set_equilibrium_threshold(threshold(problem, precision))
            warm = _settings(problem, sim, problem.limit * 0.5, duration=20 * problem.limit * 0.5)
            start(sim, problem, warm.dt)
            _run(sim, warm)             # compile + prime every kernel a timed run uses
        return sim

    def drop(self):
        self.sims.clear()


def threshold(problem, precision):
    """The equilibrium threshold `make_simulation` would set (tolerance × load, or the round-off
    floor), or −1 (never) for a problem that runs its whole duration."""
    from engine.run.runner import roundoff_force
    if not problem.stop_equilibrium:
        return -1.0
    scale = problem.model.load_scale()
    return max(problem.tolerance * (scale if scale > 0 else 1.0), roundoff_force(problem.model, precision))


def start(sim, problem, dt):
    sim.dt = float(dt)
    sim.set_state(problem.start)
    sim.reset_ledgers()


def _run(sim, st):
    from engine.run.runner import run
    return run(sim, st)


def step_time(sim, problem, runs):
    """Seconds per step: the minimum over BLOCK_REPEATS timed blocks of at least BLOCK_SECONDS.
    A block is made of stretches of sim.advance from the start state at the dt of the longest
    of `runs` [(dt, outcome)] that did not diverge, each stretch no longer than that run (the
    same steps, so the state stays finite: a block never runs into a blow-up, which the run
    loop's checks would have stopped), never stopping at rest. Every ladder dt runs the same
    kernel. When every run diverged: the longest run's own wall time per step."""
    ok = [(out.steps, dt) for dt, out, _ in runs if out.status != "diverged" and out.steps > 0]
    if not ok:
        steps, wall = max((out.steps, w) for _, out, w in runs)
        return wall / max(steps, 1)
    limit, dt = max(ok)
    sim.set_equilibrium_threshold(-1.0)
    best = math.inf
    try:
        for _ in range(BLOCK_REPEATS):
            took, done = 0.0, 0
            for _ in range(MAX_STRETCHES):
                if took >= BLOCK_SECONDS:
                    break
                n = 1000 if done == 0 else int(1.2 * (BLOCK_SECONDS - took) * done / max(took, 1e-9)) + 1
                n = max(1, min(n, limit - 1))
                start(sim, problem, dt)
                sim.advance(1)                 # prime outside the timing
                t0 = time.perf_counter()
                sim.advance(n)
                took += time.perf_counter() - t0
                done += n
            best = min(best, took / done)
    finally:
        sim.set_equilibrium_threshold(threshold(problem, sim.precision))
    return best


def timed(sim, problem, dt):
    """(outcome, wall time [s]) of one run of `problem` at `dt`."""
    st = _settings(problem, sim, dt)
    start(sim, problem, dt)
    t0 = time.perf_counter()
    out = _run(sim, st)
    return out, time.perf_counter() - t0


def sweep(problems, integrators=INTEGRATORS, precisions=PRECISIONS, fracs=None, engines=None,
          on_row=None, reference_runs=False):
    """Rows (dicts) for every problem × integrator × precision × dt of the ladder. A row holds
    the measured `value` and, where the problem has its reference already, the `error`.
    `reference_runs`: also run (untimed) each problem without a reference at its `reference_dt`
    (verlet f64 only) and return those outcomes' values as {problem key: value}."""
    engines = engines or Engines(problems)
    rows, refs = [], {}
    for integ in integrators:
        for prec in precisions:
            for p in problems:
                sim = engines.get(integ, prec, p)
                runs = []
                for f, dt in p.dts(fracs):
                    out, run_wall = timed(sim, p, dt)
                    runs.append((dt, out, run_wall))
                per_step = step_time(sim, p, runs)
                for (f, dt), (_, out, run_wall) in zip(p.dts(fracs), runs):
                    wall = out.steps * per_step
                    diverged = out.status == "diverged"
                    value = None if diverged else np.asarray(p.measure(out), float)
                    row = {"problem": p.key, "integrator": integ, "precision": prec, "dt_fraction": f,
                           "dt": dt, "steps": out.steps, "simulated_s": out.time, "status": out.status,
                           "wall_s": wall, "wall_per_simulated_s": wall / out.time if out.time > 0 else math.nan,
                           "step_s": per_step, "run_wall_s": run_wall, "value": value, "error": math.nan}
                    if p.reference is not None and value is not None:
                        row["error"] = rel_error(value, p.reference, p.scale)
                    rows.append(row)
                    if on_row:
                        on_row(row)
                if reference_runs and integ == "verlet" and prec == "f64" and p.reference is None:
                    start(sim, p, p.reference_dt)
                    out = _run(sim, _settings(p, sim, p.reference_dt))
                    if out.status == "diverged":
                        raise RuntimeError(f"the reference run at dt = {p.reference_dt:.3g} s diverged: {out.message}")
                    refs[p.key] = np.asarray(p.measure(out), float)
    return (rows, refs) if reference_runs else rows


def fill_errors(rows, problems):
    """Errors for rows measured before their problem's reference was known."""
    by_key = {p.key: p for p in problems}
    for r in rows:
        p = by_key[r["problem"]]
        if r["value"] is not None and p.reference is not None:
            r["error"] = rel_error(r["value"], p.reference, p.scale)
    return rows


def observed_order(rows, problem, integ, prec="f64"):
    """Slope of log(error) against log(dt) over the three smallest dt of a problem (the
    asymptotic range), leaving out diverged runs and errors above 10%."""
    pts = sorted((r["dt"], r["error"]) for r in rows if r["problem"] == problem and r["integrator"] == integ
                 and r["precision"] == prec and math.isfinite(r["error"]) and 0 < r["error"] < 0.1)
    if len(pts) < 2:
        return float("nan")
    pts = pts[:3]
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


TIE = 0.15                # wall times within this fraction of the cheapest are equally cheap


def recommend(rows, target, problem=None):
    """The cheapest row whose error is at most `target`, or None. Rows within TIE of the least
    wall time are a tie (timing noise on a shared machine is of that order): the most accurate
    of them, so that two runs of the study name the same setting."""
    ok = [r for r in rows if (problem is None or r["problem"] == problem)
          and math.isfinite(r["error"]) and r["error"] <= target]
    if not ok:
        return None
    cheapest = min(r["wall_s"] for r in ok)
    return min((r for r in ok if r["wall_s"] <= (1 + TIE) * cheapest), key=lambda r: (r["error"], r["wall_s"]))


def recommendation_line(row, target, label=""):
    pre = f"{label}: " if label else ""
    if row is None:
        return f"{pre}no setting reached an error of {target:.2g}; try a smaller dt than the ladder's"
    return (f"{pre}{row['integrator']} {row['precision']} at dt = {row['dt']:.2g} s: "
            f"{_pct(row['error'])} error, {row['wall_s']:.2g} s for {row['simulated_s']:.3g} s simulated")


def _pct(e):
    p = 100 * e
    return f"{p:.2g}%" if p >= 1e-3 else f"{e:.1e}"
