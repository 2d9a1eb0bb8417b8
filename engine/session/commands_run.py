"""Run control behind a `Session` (engine/session/commands.py): the live Taichi simulation, running or
paused, substeps per frame and dt as a fraction of the stable limit. The run starts with the
scene's own settings (`RunSettings`: its dt, `dt: auto` as `fpm run` takes it, duration,
equilibrium stop and tolerance), so the window's verdict is `fpm run`'s (engine/run/watch.py).

Simulations are cached one per effect set, each with spare capacity, so an edit that adds or
removes particles and rods re-uploads arrays without recompiling a kernel, and switching an
effect back is instant."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from engine.core import pool
from engine.run import stability
from engine.model.model import Model, State


def same_state(a: State, b: State) -> bool:
    """Whether two states are the same, byte for byte (−0.0 is not 0.0)."""
    def eq(p, q):
        p, q = np.asarray(p), np.asarray(q)
        return p.dtype == q.dtype and p.shape == q.shape and p.tobytes() == q.tobytes()
    if not (eq(a.x, b.x) and eq(a.v, b.v) and eq(a.eps_p, b.eps_p) and eq(float(a.t), float(b.t))):
        return False
    if a.rot is None or b.rot is None:
        return a.rot is None and b.rot is None
    return a.rot.keys() == b.rot.keys() and all(eq(a.rot[k], b.rot[k]) for k in a.rot)


class RunControl:
    def __init__(self, integrator="verlet", precision="f64", slack=256, settings=None, fixed_dt=None):
        """`settings`: the scene's RunSettings (fpm run's); `fixed_dt`: the scene's own dt when it
        gives a number (None: `dt: auto`). Without settings: dt: auto, an open-ended run, no
        equilibrium stop."""
        self.integrator, self.precision = integrator, precision
        self.slack = slack
        self.settings = settings
        self.fixed_dt = fixed_dt              # the scene's dt until the dt slider is moved
        self.dt_moved = False                 # the slider set dt: the user's step, kept as it is
        self.running = False
        self.substeps = 100
        self.dt_fraction = stability.SAFETY   # dt as a fraction of the stable limit (auto: SAFETY)
        self.sim = None
        self.model, self.effects = None, None
        self._sims = {}

    @property
    def duration(self) -> float:
        return self.settings.duration if self.settings is not None else math.inf

    @property
    def stop_equilibrium(self) -> bool:
        return bool(self.settings is not None and self.settings.stop_equilibrium)

    def settings_now(self):
        """The settings the live run has now (its dt and effects): what its watch checks with."""
        from engine.run.runner import RunSettings
        base = self.settings or RunSettings(dt=self.sim.dt, integrator=self.integrator, precision=self.precision,
                                            duration=math.inf, stop_equilibrium=False, tolerance=1e-6,
                                            effects=self.effects, layout="fused")
        auto = getattr(base, "dt_auto", False) and not self.dt_moved    # only dt: auto follows the geometry
        return dataclasses.replace(base, dt=self.sim.dt, effects=self.effects, integrator=self.integrator,
                                   warnings=[], dt_auto=auto)

    def dt_for(self, model, effects) -> float:
        """The scene's fixed dt, or dt: auto (as `fpm run` computes it) × dt_fraction / SAFETY."""
        if self.fixed_dt is not None:
            return self.fixed_dt
        duration = self.duration if math.isfinite(self.duration) else 1.0
        try:
            dt = stability.auto_dt(model, effects, duration, self.integrator)
        except stability.NoStableStep:      # a live edit took taylor2's damping away: verlet's step
            dt = stability.auto_dt(model, effects, duration)     # (the window shows the energy gain)
        return dt * (self.dt_fraction / stability.SAFETY)

    def capacity(self, model: Model) -> dict:
        return {"particles": model.n_particles + self.slack, "rods": model.n_rods + 2 * self.slack,
                "loads": model.n_loads + 64, "schedule": len(model.sched_t) + 16,
                "moving": model.n_moving + 8, "path": len(model.path_node) + 256}

    def load(self, model: Model, effects, state: State):
        """Run `model` with `effects` from `state`: the cached simulation for the effect set when
        it has room, else a new one; dt: `dt_for`; the equilibrium threshold as `fpm run` sets it."""
        dt = self.dt_for(model, effects)
        sim = self._sims.get(effects)
        fresh = sim is None or not sim.fits(model)
        if fresh:
            sim = pool.acquire(model, effects=effects, integrator=self.integrator,   # kept, re-filled
                               precision=self.precision, dt=dt, layout="fused", capacity=self.capacity(model),
                               stop_equilibrium=self.stop_equilibrium)
            self._sims[effects] = sim
        else:
            sim.upload_model(model)
        sim.dt = dt
        # a simulation just built or re-filled holds model.state() already: setting it again
        # would only cost a kernel (the window's first frame waited for it)
        if not (fresh and same_state(state, model.state())):
            sim.set_state(state)
        self.sim, self.model, self.effects = sim, model, effects
        self.arm_equilibrium()

    def arm_equilibrium(self, on=True):
        """The equilibrium stop armed with `fpm run`'s threshold (on), or off (a run that goes on
        past its equilibrium)."""
        if not self.stop_equilibrium:
            return
        from engine.run.runner import equilibrium_threshold
        threshold = equilibrium_threshold(self.model, self.settings_now(), self.sim.origin)[0] if on else -1.0
        self.sim.set_equilibrium_threshold(threshold)

    def upload(self, model: Model, state: State):
        """The same effects and dt, another model of the same size (a grab's support change)."""
        self.model = model
        self.sim.upload_model(model)
        self.sim.set_state(state)

    def state(self) -> State:
        return self.sim.get_state()

    def toggle(self):
        self.running = not self.running

    def step(self, n=None):
        """Advance one frame's worth of substeps (or n)."""
        return self.sim.advance(self.substeps if n is None else n)

    def frame(self):
        if self.running:
            self.step()

    def set_dt_fraction(self, fraction, model, effects, state):
        """dt = fraction × the stable limit (above 1 the explicit step diverges: the paper's
        lesson), `model` with `effects` running on from `state`."""
        self.dt_fraction = float(min(max(fraction, 0.01), 2.0))
        self.fixed_dt = None                  # the slider sets dt from here on
        self.dt_moved = True
        self.load(model, effects, state)

    def set_substeps(self, n):
        self.substeps = int(max(1, min(100000, n)))
