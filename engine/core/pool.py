"""Compiled simulations kept for reuse: building a `Simulation` costs 1.5–4 s even for a
configuration seen before (Taichi materialises every kernel of a data-oriented instance anew:
≈ 0.85 s of AST transform and ≈ 0.6 s loading ≈ 41 kernels, plus one `from_numpy` kernel per
field), while re-filling one costs milliseconds. `acquire` hands back a kept simulation built
with the same options and enough room, re-filled as a fresh one starts (`upload_model`,
`set_state`, `reset_ledgers`, `dt`, the equilibrium threshold 0, its two counters 0);
tests/test_pool.py shows the result files byte-identical to a fresh instance's, at a larger
capacity and after other scenes.

What a kept simulation was compiled for is its key: its plan (engine/core/plan.py: effects,
integrator, precision, layout, equilibrium tracking, static mode, walls, dimension). Small models get capacities rounded up to
a power of two (so that many scenes share one compiled simulation); the padding is inert (every
loop runs to the model's own counts, padded entries are zero or neutral). Except collisions: the
broad-phase grid is sized from the particle capacity, so a collision scene is kept only at its
exact sizes. A simulation still referenced elsewhere (a caller keeps it) is never handed out
again, nor one whose contact switches someone changed (`_switches`). Models larger than
POOL_MAX_SIZE are built exactly as before and not kept (their memory matters more than a
compile). The pool is per process; `disabled()` turns it off (tests compare against fresh).
"""
from __future__ import annotations

import contextlib
import dataclasses
import gc
import sys

from engine.model.effects import infer_effects
from engine.core.plan import choose_plan
from engine.core.simulation import Simulation

POOL_MAX_SIZE = 4096     # particles + rods up to which a simulation is kept for reuse
POOL_SLOTS = 16          # simulations kept at most; the least recently used goes first
MIN_CAPACITY = 16        # the smallest rounded capacity

_kept: list = []         # [key, capacity, simulation, switches], most recently used last
_enabled = True
stats = {"built": 0, "reused": 0}


def _round(n: int) -> int:
    return max(MIN_CAPACITY, 1 << max(0, int(n) - 1).bit_length())


def _sizes(model) -> dict:
    return {"particles": model.n_particles, "rods": model.n_rods, "loads": model.n_loads,
            "schedule": len(model.sched_t), "moving": model.n_moving, "path": len(model.path_node)}


def _key(model, effects, integrator, precision, stop_equilibrium, layout, static, team=None):
    """What a simulation is compiled for: its plan (engine/core/plan.py), less the ledger blocks that
    follow from the capacity ("auto" and "fused" on the CPU are the same plan)."""
    P = choose_plan(model, effects, integrator, precision, layout, stop_equilibrium, static, team=team)
    return dataclasses.replace(P, ledger_block=0, n_ledger=0, measure_block=0, n_measure=0)


def _switches(sim):
    """The compile-time choices a user can still change on a built simulation (tests do: the
    contact sweeps' skip and margin); a kept one whose choices changed is not reused."""
    return (sim.plan, sim.d.cs.revisit_all, sim.d.cs.margin)


def _free(entry) -> bool:
    """Nobody but the pool holds the entry's simulation: its references are the entry's slot,
    this frame's name and getrefcount's argument. A finished run leaves reference cycles
    (frames, closures) that hold it until the collector runs."""
    sim = entry[2]
    if sys.getrefcount(sim) <= 3:
        return True
    gc.collect()
    return sys.getrefcount(sim) <= 3


def acquire(model, effects=None, integrator="verlet", precision="f64", dt=1e-4,
            stop_equilibrium=False, layout="auto", static=False, capacity=None, team=None) -> Simulation:
    """A simulation of `model` with these options (`Simulation`'s), as a fresh one starts: a
    kept one re-filled when one fits, else a new one (kept if the model is small). `capacity`:
    room at least this large (`Simulation`'s dict; live edits grow the model)."""
    if not isinstance(effects, frozenset):
        effects = infer_effects(model, effects)       # as Simulation does
    opts = dict(effects=effects, integrator=integrator, precision=precision, dt=dt,
                stop_equilibrium=stop_equilibrium, layout=layout, static=static, team=team)
    size = model.n_particles + model.n_rods
    need = {n: max(v, (capacity or {}).get(n, 0)) for n, v in _sizes(model).items()}
    if not _enabled or size > POOL_MAX_SIZE:
        return Simulation(model, capacity=capacity, **opts)
    key = _key(model, effects, integrator, precision, stop_equilibrium, layout, static, team)
    exact = "collisions" in effects
    for k, entry in enumerate(_kept):
        if entry[0] != key or any((entry[1][n] != v) if exact else (entry[1][n] < v)
                                  for n, v in need.items()) or not entry[2].fits(model):
            continue      # (fits: also the rows of a parallel layout's material table)
        if _switches(entry[2]) != entry[3]:
            del _kept[k]          # changed by its user: never hand it out again
            break
        if not _free(entry):
            continue
        _kept.append(_kept.pop(k))
        sim = entry[2]
        sim.refill(model, dt)
        stats["reused"] += 1
        return sim
    cap = dict(need) if exact else {n: _round(v) for n, v in need.items()}
    sim = Simulation(model, capacity=cap, **opts)
    stats["built"] += 1
    _kept.append([key, cap, sim, _switches(sim)])
    if len(_kept) > POOL_SLOTS:
        del _kept[0]
    return sim


def capacities() -> list:
    """The capacities of the kept simulations (copies), least recently used first."""
    return [dict(entry[1]) for entry in _kept]


def holds(sim) -> bool:
    """Whether the pool keeps this simulation (to hand out again)."""
    return any(entry[2] is sim for entry in _kept)


def clear():
    """Forget every kept simulation."""
    _kept.clear()


@contextlib.contextmanager
def disabled():
    """Within: `acquire` builds a new simulation every time, at the model's exact sizes."""
    global _enabled
    before, _enabled = _enabled, False
    try:
        yield
    finally:
        _enabled = before
