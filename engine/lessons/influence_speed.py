"""A load crossing at speed against the static influence line (docs/dynamics.md).

A downward load P travels along the path at speed V (a moving load, shared between the
end particles of its segment); the structure starts at rest, unloaded, with the scene's masses
and damping, elastic (no yield, no buckling) and without the scene's own loads and gravity, so
that the rod force per newton is what the load alone does. P is sized as the influence line's
engine runs are (engine/lessons/influence.py): peak strain about TARGET_STRAIN, the linear range; the
history is reported per newton. Against the load's position s = V·(t − 0) the dynamic force
N(t)/P lies beside the static line η(s); the dynamic amplification is the extreme of the dynamic
force on the side of the static line's extreme over that extreme, max(sign·N/P) / max|η|, over
the crossing and the free vibration after it (TAIL crossing times).
"""
from __future__ import annotations

import math

import numpy as np

from engine.lessons.force_method import TARGET_STRAIN
from engine.model.model import path_distances, path_share
from engine.analysis.stiffness_sparse import solve_many

TAIL = 0.25          # the run goes on for this fraction of the crossing time after the load leaves
SAMPLES = 1500       # force samples of one run at most


def _bare(model):
    """The structure alone: unstrained rest lengths, no loads, no gravity, elastic."""
    from engine.lessons.influence import _unstrained
    m = _unstrained(model)
    L = 0
    return m.with_changes(
        load_node=np.zeros(L, np.int32), load_force=np.zeros((L, m.dim)), load_ramp=np.zeros(L),
        load_sched_start=np.zeros(L, np.int32), load_sched_len=np.zeros(L, np.int32),
        sched_t=np.zeros(0), sched_f=np.zeros(0), gravity=np.zeros(m.dim),
        yield_tension=np.full(m.n_rods, np.inf), yield_compression=np.full(m.n_rods, np.inf),
        euler_load=None, events=(),
        move_force=np.zeros((0, m.dim)), move_speed=np.zeros(0), move_start=np.zeros(0),
        move_ramp=np.zeros(0), move_sched_start=np.zeros(0, np.int32), move_sched_len=np.zeros(0, np.int32),
        move_path_start=np.zeros(0, np.int32), move_path_len=np.zeros(0, np.int32),
        path_node=np.zeros(0, np.int32), path_s=np.zeros(0))


def static_line(model, path, s, rod):
    """(len(s),) the exact static force in `rod` per newton of a downward unit load at the
    distances s along the path (0 off the path)."""
    path = np.asarray(path, np.int32)
    sn = path_distances(model.x0, path)
    F = np.zeros((len(s), model.n_particles, model.dim))
    for k, sk in enumerate(s):
        at = path_share(path, sn, sk)
        if at is not None:
            a, b, w = at
            F[k, a, -1] -= 1.0 - w
            F[k, b, -1] -= w
    N, _ = solve_many(model, F)
    return N[:, rod]


def crossing(model, rod, path, speed, integrator="verlet", precision="f64", samples=SAMPLES,
             max_steps=None) -> dict:
    """The rod's force history under a downward load crossing the path at `speed` [m/s]:
    `time` [s], `position` s = V·t [m] (beyond the path's length after it left), `dynamic` and
    `static` (per newton), `amplification`, `load` (the P used [N]), `steps`, `dt`, `status`."""
    from engine.model.effects import infer_effects
    from engine.run.runner import RunSettings, make_simulation, run
    from engine.run import stability
    base = _bare(model)
    length = float(path_distances(base.x0, np.asarray(path))[-1])
    # the static line at the panel points and midpoints, for its extreme and the load's size
    s_grid = np.linspace(0.0, length, 4 * (len(path) - 1) + 1)
    eta_grid = static_line(base, path, s_grid, rod)
    peak_static = float(eta_grid[np.argmax(np.abs(eta_grid))])
    from engine.lessons.influence import unit_loads
    seg = np.repeat(np.arange(len(path) - 1), 2)
    frac = np.tile([0.0, 0.5], len(path) - 1)
    N_all, _ = solve_many(base, unit_loads(base, list(path), seg, frac))
    strain = float(np.abs(N_all / base.EA).max()) or 1.0
    P = TARGET_STRAIN / strain
    down = np.zeros(base.dim)
    down[-1] = -P
    m = base.with_moving_load(path, down, speed)
    duration = (1.0 + TAIL) * length / speed
    effects = infer_effects(m)
    dt = stability.auto_dt(m, effects, duration)
    total = max(1, math.ceil(duration / dt * (1 - 1e-12)))
    if max_steps is not None and total > max_steps:
        raise ValueError(f"--speed {speed:g}: the crossing takes {total:,} steps (dt = {dt:.3g} s, "
                         f"{duration:.3g} s), more than --max-steps {max_steps:,}")
    st = RunSettings(dt=dt, integrator=integrator, precision=precision, duration=duration,
                     stop_equilibrium=False, tolerance=1e-6, effects=effects)
    every = max(1, -(-total // samples))
    probe = [{"kind": "rod", "index": rod, "id": model.rod_ids[rod], "quantity": "force"}]
    out = run(make_simulation(m, st), st, probes=probe, history_every=every)
    hist = np.array(out.history).reshape(-1, 2)
    t, dyn = hist[:, 0], hist[:, 1] / P
    s = speed * t
    stat = static_line(base, path, np.minimum(s, length + 1.0), rod)   # 0 once the load has left
    sign = 1.0 if peak_static >= 0 else -1.0
    amp = float((sign * dyn).max() / abs(peak_static)) if peak_static != 0 else math.nan
    return {"speed": float(speed), "time": t, "position": s, "dynamic": dyn, "static": stat,
            "amplification": amp, "static_peak": peak_static, "load": P, "steps": out.steps,
            "dt": dt, "status": out.status, "length": length}
