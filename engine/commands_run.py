"""Run control behind a `Session` (engine/commands.py): the live Taichi simulation, running or
paused, substeps per frame and dt as a fraction of the stable limit.

Simulations are cached one per effect set, each with spare capacity, so an edit that adds or
removes particles and rods re-uploads arrays without recompiling a kernel, and switching an
effect back is instant."""
from __future__ import annotations

from . import pool, stability
from .model import Model, State


class RunControl:
    def __init__(self, integrator="verlet", precision="f64", slack=256):
        self.integrator, self.precision = integrator, precision
        self.slack = slack
        self.running = False
        self.substeps = 100
        self.dt_fraction = stability.SAFETY   # dt as a fraction of the stable limit (auto: SAFETY)
        self.sim = None
        self.model, self.effects = None, None
        self._sims = {}

    def capacity(self, model: Model) -> dict:
        return {"particles": model.n_particles + self.slack, "rods": model.n_rods + 2 * self.slack,
                "loads": model.n_loads + 64, "schedule": len(model.sched_t) + 16,
                "moving": model.n_moving + 8, "path": len(model.path_node) + 256}

    def load(self, model: Model, effects, state: State):
        """Run `model` with `effects` from `state`: the cached simulation for the effect set when
        it has room, else a new one; dt from the stable limit × dt_fraction."""
        try:
            dt = stability.auto_dt(model, effects, 1.0, self.integrator)
        except stability.NoStableStep:      # a live edit took taylor2's damping away: verlet's step
            dt = stability.auto_dt(model, effects, 1.0)     # (the window shows the energy gain)
        dt *= self.dt_fraction / stability.SAFETY
        sim = self._sims.get(effects)
        if sim is None or not sim.fits(model):
            sim = pool.acquire(model, effects=effects, integrator=self.integrator,   # kept, re-filled
                               precision=self.precision, dt=dt, layout="fused", capacity=self.capacity(model))
            self._sims[effects] = sim
        else:
            sim.upload_model(model)
        sim.dt = dt
        sim.set_state(state)
        self.sim, self.model, self.effects = sim, model, effects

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
        self.load(model, effects, state)

    def set_substeps(self, n):
        self.substeps = int(max(1, min(100000, n)))
