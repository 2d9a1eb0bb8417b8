"""One verdict everywhere: the stops and checks of a run (docs/numerics.md, "One verdict").

`fpm run`, `fpm render` and the window step a simulation through the same stops — a check every
`check_every(model)` steps, the collapse watch's grid of steps, the end of the duration, all fixed
by the scene — and decide at each with the same checks, in this order:

- diverged: a non-finite state (the last checked state is brought back), a mechanical energy
  above ENERGY_FACTOR × the energy supplied plus the scene's round-off floor, or a rod strain
  above STRAIN_BOUND;
- collapsed: the collapse watch (engine/analysis/collapse.py) — looked at before the strain bound, never
  on a non-finite or runaway state;
- equilibrium: the step kernel's own residual count reached `stop: equilibrium`;
- completed: the duration's steps are done.

The window takes a frame's steps up to the next stop at most, so it meets the same verdict at
the same step as `fpm run` on the same scene and settings.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine.run import stability

ENERGY_FACTOR = 10.0     # mechanical energy above ten times the energy supplied → diverged
ENERGY_FLOOR = 1e-6      # ... plus this fraction of the scene's energy scale (`energy_scale`)
STRAIN_BOUND = 0.5       # a rod stretched or squashed by half its length: a mechanism or too soft
CHECK_WORK = 20_000_000  # (particles + rods) × steps between two checks (measured: a check costs
                         # ~1.2 steps at 1e6 rods, 3.4 at 1e5, ~230 at 1e3: ≤ 2.5% at every size)
CHECK_MIN, CHECK_MAX = 100, 1 << 18   # steps between checks
ENDED = ("completed", "equilibrium", "collapsed", "diverged")
OPEN_DURATION = 10.0     # [s] an open-ended run (the window's empty canvas) looks for a collapse
                         # as a run of this length would


def total_steps(duration, dt) -> int:
    """A run takes ceil(duration / dt) steps (at least one)."""
    return max(1, math.ceil(duration / dt * (1 - 1e-12)))


def check_every(model) -> int:
    """Steps between divergence checks: a function of the scene's size only (reproducible)."""
    size = max(1, model.n_particles + model.n_rods)
    return int(min(CHECK_MAX, max(CHECK_MIN, -(-CHECK_WORK // size))))


def energy_scale(model, energy0) -> float:
    """The scene's own energy scale [J]: the largest external force (gravity included, loads at
    their full value) times the structure's size, plus its initial mechanical energy."""
    size = float(np.ptp(model.x0, axis=0).max()) if model.n_particles > 1 else 0.0
    if model.n_rods:
        size = max(size, float(model.rest_length.max()))
    if size <= 0:
        size = float(model.radius.max()) if model.n_particles else 1.0
    with np.errstate(all="ignore"):
        scale = model.load_scale() * size + abs(energy0)
    return float(scale) if math.isfinite(scale) else 0.0


@dataclass
class Ledger:
    """What the divergence check compares against: the energy at the start and the floor."""
    energy0: float
    floor: float


def finite(e) -> bool:
    """Whether a ledger (`Simulation.measure`) comes from a finite state."""
    return all(math.isfinite(e[k]) for k in ("kinetic", "strain", "work_loads", "gravity_potential",
                                             "max_displacement", "sum_displacement2"))


def check(sim, e, ledger, since):
    """One divergence check at the current step (`e`: sim.measure() there): None (carry on) or
    (status, message, keep) with keep "last" (restore the last checked state: this one is not
    finite), "now" (keep this one) or "strain" (keep this one; diagnosed as a strain-bound stop)."""
    mech = e["kinetic"] + e["strain"]
    supplied = ledger.energy0 + e["work_loads"] - e["gravity_potential"]
    if not finite(e):
        return "diverged", f"the state became non-finite between t = {since:.4g} s and {sim.t:.4g} s", "last"
    if mech > ENERGY_FACTOR * max(supplied, 0.0) + ledger.floor:
        return "diverged", (f"mechanical energy {mech:.3g} J exceeds {ENERGY_FACTOR:g}× the energy supplied "
                            f"({max(supplied, 0.0):.3g} J) by more than the scene's round-off floor "
                            f"({ledger.floor:.3g} J) at t = {sim.t:.4g} s"), "now"
    if e["max_strain"] > STRAIN_BOUND:
        return "diverged", (f"a rod's strain reached {e['max_strain']:.2g} (bound {STRAIN_BOUND:g}) "
                            f"at t = {sim.t:.4g} s"), "strain"
    return None


def locate_blowup(sim, snap, span, ok, noticed=None):
    """Replay the `span` steps after the snapshot `snap` (the last check, which passed) by
    bisection and leave `sim` at the last state that passes `ok(sim.measure())`: returns
    (k, e) with k the steps after `snap` to it and e the ledger of step k + 1, the first that
    fails. `noticed` (≤ span): where the failure was seen, used instead of `span` when the state
    after `span` steps passes (a failure that did not last). Costs about 2 × `span` steps and
    log2(span) snapshots; runs only after a divergence (docs/numerics.md)."""
    threshold = float(sim.d.ctl.eq_threshold[None])
    sim.set_equilibrium_threshold(-1.0)      # no equilibrium stop inside the replay
    sim.restore(snap)
    if noticed is not None and noticed < span:
        sim.advance(span)
        if ok(sim.measure()):
            span = noticed
        sim.restore(snap)
    lo, hi, base = 0, span, snap
    while hi - lo > 1:
        mid = (lo + hi) // 2
        sim.advance(mid - lo)
        if ok(sim.measure()):
            base, lo = sim.snapshot(), mid
        else:
            sim.restore(base)
            hi = mid
    sim.restore(base)
    sim.advance(1)                          # the first failing step, for the message
    bad = sim.measure()
    sim.restore(base)
    sim.set_equilibrium_threshold(threshold)
    return lo, bad


def blowup_message(e, ledger, step, t) -> str:
    """What failed at the first failing step of a located divergence."""
    if not finite(e):
        return f"the state became non-finite at step {step} (t = {t:.6g} s)"
    if e["max_strain"] > STRAIN_BOUND:
        return f"a rod's strain reached {e['max_strain']:.2g} (bound {STRAIN_BOUND:g}) at step {step} (t = {t:.6g} s)"
    mech = e["kinetic"] + e["strain"]
    supplied = max(ledger.energy0 + e["work_loads"] - e["gravity_potential"], 0.0)
    return (f"mechanical energy {mech:.3g} J exceeded {ENERGY_FACTOR:g}× the energy supplied "
            f"({supplied:.3g} J) at step {step} (t = {t:.6g} s)")


class RunWatch:
    """The stops and the verdict of one run of `sim` under the settings `st`, from where `sim`
    stands now. Drive it with `next_stop`, `stepped` and `at_stop`; `status` is "running" until
    one of ENDED, with `message` and `time`; `warnings` holds what it found on the way (dt
    lowered, not at rest yet) and `dt` the step it ended with."""

    def __init__(self, sim, st):
        from engine.analysis.collapse import CollapseWatch
        model = sim.model
        self.sim, self.st = sim, st
        open_ended = not math.isfinite(st.duration)
        self.total = 1 << 62 if open_ended else total_steps(st.duration, st.dt)
        sim.prime()
        e0 = sim.measure()
        energy0 = e0["kinetic"] + e0["strain"]
        self.ledger = Ledger(energy0, ENERGY_FLOOR * energy_scale(model, energy0))
        self.every = check_every(model)
        grid_total = total_steps(OPEN_DURATION, st.dt) if open_ended else self.total
        self.collapse = CollapseWatch(model, grid_total, sim.steps_taken, self.every)
        from engine.analysis.events import EventSchedule
        self.events = EventSchedule(model, st.dt, sim.t)    # sudden member loss (engine/analysis/events.py)
        self.events.apply(sim, 0, st.warnings, self.collapse)
        self.done = 0
        self.good = (sim.snapshot(), sim.t, 0)      # the last checked (finite) state
        self.status, self.message, self.time = "running", "", sim.t
        self.kept_time = math.inf                   # history rows after this time are dropped
        # above the stable step the explicit step itself grows every mode: rods that reach their
        # limits then are the blow-up, not a collapse
        self.unstable_dt = st.dt > stability.critical_dt(model, st.effects, st.integrator).dt
        # dt: auto follows the geometry (a snap-through stiffens a component): looks on its own
        # grid, off (no cost) where nothing can stiffen (stability.GeometryWatch)
        self.geo = stability.GeometryWatch(model, st.effects, st.integrator, st.dt, getattr(st, "dt_auto", False))
        self.warnings, self.dt = self.geo.warnings, st.dt

    @property
    def ended(self) -> bool:
        return self.status != "running"

    def next_stop(self, *periods) -> int:
        """The next step (counted from the watch's start) at which the run must stop: a check,
        a collapse look, the end, or a multiple of one of `periods` (history rows, frames)."""
        done = self.done
        stop = min(self.total, (done // self.every + 1) * self.every,
                   done + self.collapse.steps_to_next(done), done + self.events.steps_to_next(done),
                   max(self.geo.next_at, done + 1))
        for k in periods:
            if k:
                stop = min(stop, (done // k + 1) * k)
        return stop

    def stepped(self, n):
        """`n` more steps were taken."""
        self.done += n

    def at_stop(self, drawing=False):
        """Check the run where it stands (a stop, or equilibrium reached on the way) and set the
        verdict. `drawing`: a frame is drawn here, so the divergence check runs too."""
        sim, done, st = self.sim, self.done, self.st
        self.events.apply(sim, done, st.warnings, self.collapse)    # due here: before the checks
        if self.geo.active and done >= self.geo.next_at and not sim.reached_equilibrium:
            lowered = self.geo.look(sim.get_state(), done, sim.t)
            if lowered:                 # the geometry stiffened: a smaller dt from here on
                sim.dt = self.dt = lowered
                if math.isfinite(st.duration):
                    self.total = done + max(1, math.ceil((st.duration - sim.t) / lowered * (1 - 1e-12)))
        checking = done % self.every == 0 or drawing or done >= self.total or sim.reached_equilibrium
        watching = self.collapse.due(sim)
        e = sim.measure() if checking or watching else None
        # the divergence check wherever the state is measured anyway: a blow-up of a structure
        # with yield limits is found as a divergence, before it can look like a collapse
        verdict = check(sim, e, self.ledger, self.good[1]) if e is not None else None
        # a mechanism after yielding is a collapse (physics), not a divergence: looked at before
        # the strain bound, never on a non-finite or energy-runaway state
        if (verdict is None or verdict[2] == "strain") and watching and self.collapse.update(sim, e):
            if not self.unstable_dt:
                self._end("collapsed", self.collapse.message)
                return
            verdict = ("diverged", f"the rods reached their limits and the structure ran away at "
                                   f"t = {sim.t:.4g} s", "here")
        if verdict:
            status, message, keep = verdict
            if keep in ("last", "now"):     # replay from the last check: the step before the blow-up
                snap, _, done_good = self.good
                # the replay runs from the last check of the grid to the next one, wherever the
                # blow-up was noticed (a run at the grid, a render at a frame, the window at a
                # frame's finiteness guard): the same interval, so the same step for all of them
                grid = min((done_good // self.every + 1) * self.every, self.total)
                ok = lambda e_: check(sim, e_, self.ledger, 0.0) is None      # noqa: E731
                k, bad = locate_blowup(sim, snap, max(grid, done) - done_good, ok,
                                       noticed=done - done_good)
                self.done = done_good + k
                message = blowup_message(bad, self.ledger, self.done + 1, sim.t + sim.dt)
                self.kept_time = sim.t
            self._end(status, stability.diagnose(sim.model, st.effects, sim.dt, st.integrator, sim.get_state(),
                                                 message, strain_bound=keep == "strain", step=self.done))
            return
        if done % self.every == 0 and done < self.total and not sim.reached_equilibrium:
            self.good = (sim.snapshot(), sim.t, done)      # the grid's checks only (see above)
        if sim.reached_equilibrium:
            self._end("equilibrium", "")
        elif done >= self.total:
            if st.stop_equilibrium:         # the duration ran out before rest
                self.warnings.append(stability.rest_warning(sim.model, st.effects, sim.residual,
                                                            float(sim.d.ctl.eq_threshold[None]), sim.t))
            self._end("completed", "")

    def guard(self):
        """Between stops (a window's frame): a state that is no longer finite ends the run at
        once, as the next stop would (the last checked state comes back, the same in both), so
        a non-finite state is never drawn."""
        if not self.ended and not finite(self.sim.measure()):
            self.at_stop(drawing=True)

    def _end(self, status, message):
        self.status, self.message, self.time = status, message, self.sim.t

    @property
    def rods_named(self) -> list:
        """Indices of the rods the verdict names: a collapse's rods in the order they reached
        their limits; a divergence's rod that sets the stable step; else none."""
        if self.status == "collapsed":
            return [r for group in self.collapse.order for r in group]
        if self.status == "diverged":
            cs = stability.critical_dt(self.sim.model, self.st.effects)
            return [cs.rod] if cs.rod >= 0 else []
        return []

    def closing_line(self) -> str:
        """`status STATUS at t = T s`: what `fpm view` prints on closing."""
        return f"status {self.status} at t = {self.time:.6g} s"
