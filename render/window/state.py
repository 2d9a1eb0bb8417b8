"""What the window knows about the live run besides the picture: real-time pacing, the
verdict of the run, the structure check and the accuracy readout.

Real time: each frame advances the simulation by speed × (wall time of the last frame), in
whole steps of dt (the remainder carries over), but never spends more than SIM_BUDGET seconds
stepping; when that cap bites the indicator says how far behind real time the run is.

The verdict (diverged, collapsed, equilibrium, completed) is the engine's run watch
(engine/run/watch.py), the one `fpm run` uses: the frame's steps stop at the watch's stops, so the
window reaches the same status at the same simulated time as `fpm run` on the same scene. An edit,
a reset or a dt change starts a new watch from where the run stands.
"""
from __future__ import annotations

import math
import time

import numpy as np

from engine.run import stability
from engine.analysis import statics
from engine.run.result import balance_error
from engine.run.watch import RunWatch

SIM_BUDGET = 0.018        # [s] of stepping per frame at most (keeps the window responsive)
CHECK_MAX = 400           # particles: above this the dense structure check would stall the window
AT_REST = 1e-6            # at rest: kinetic energy below this fraction of the strain energy ...
REST_SAMPLES = 3          # ... at this many different times in a row


def structure_check(model):
    """(message, mechanisms) with mechanisms a list of (kind, description, mode {id: [ux, uy]}).
    Uses engine.analysis.check (docs/files.md) when present; else the null space of the stiffness matrix."""
    if model.n_particles > CHECK_MAX:
        return (f"structure check not run in the window ({model.n_particles} particles > {CHECK_MAX}; "
                "use fpm check)"), [], True
    try:
        from engine.analysis.check import check_structure
    except ImportError:
        check_structure = None
    if check_structure is not None:
        c = check_structure(model)
        return c.message, [(mm.kind, mm.description, mm.mode) for mm in c.mechanisms], c.stable
    if model.n_particles == 0:
        return "empty structure", [], True
    K = statics.stiffness(model, np.arange(model.n_rods), model.EA)
    free = ~model.support.reshape(-1)
    deg = model.n_rods + int(model.support.sum()) - 2 * model.n_particles
    if not free.any():
        return f"stable, indeterminate to degree {deg}", [], True
    w, V = np.linalg.eigh(K[np.ix_(free, free)])
    scale = max(float(np.abs(w).max()), 1e-300)
    null = np.flatnonzero(w <= 1e-9 * scale)
    mechs = []
    for k in null:
        u = np.zeros(2 * model.n_particles)
        u[free] = V[:, k]
        u = u.reshape(-1, 2)
        big = float(np.abs(u).max()) or 1.0
        mode = {pid: [float(a / big), float(b / big)] for pid, (a, b) in zip(model.particle_ids, u)
                if abs(a) + abs(b) > 1e-6 * big}
        mechs.append(("mechanism", f"nodes {', '.join(list(mode)[:5])} move without stretching a rod", mode))
    if not mechs:
        word = "statically determinate" if deg == 0 else f"indeterminate to degree {deg}"
        return f"stable, {word}", [], True
    return f"unstable: {len(mechs)} mechanism(s), indeterminacy {deg}", mechs, False


def linear_forces(model, effects):
    """(rod forces [N] of the linear solution under the full loads — on a frame with its beams'
    end moments, `member_forces` —, "") where the linear solution is the answer at rest, else (None, why not): contacts, moving loads, no rods, a
    mechanism, rods at or past yield under the full load, too large for the dense solve."""
    if effects & {"collisions", "walls"}:
        return None, "contacts"
    if not model.n_rods:
        return None, "no rods"
    if model.n_moving:
        return None, "moving loads"
    if model.n_particles > CHECK_MAX:
        return None, f"more than {CHECK_MAX} particles"
    try:
        if getattr(model, "beams", None) is not None:     # a frame: its own solve (3 dof a node)
            from engine.analysis import frame_statics
            sol = frame_statics.solve(model)
            N = sol["N"]
            if np.any(N >= model.yield_tension) or np.any(-N >= model.yield_compression):
                return None, "rods yield under the full load"
            return member_forces(model, N, sol["moment"]), ""
        else:
            N = statics.solve(model)["N"]
    except statics.Mechanism:
        return None, "a mechanism"
    if np.any(N >= model.yield_tension) or np.any(-N >= model.yield_compression):
        return None, "rods yield under the full load"
    return N, ""


def member_forces(model, rod_force, moment=None):
    """What the readout compares [N]: the rods' axial forces, and on a frame besides them each
    beam's end moments over its rest length (M/L0, the end shear each makes): a cantilever's axial
    forces are zero to round-off, and measured alone its relative error was 1e12 %."""
    if getattr(model, "beams", None) is None or moment is None:
        return np.asarray(rod_force, float)
    b = model.beams.is_beam
    return np.concatenate([np.asarray(rod_force, float), (np.asarray(moment)[b] / model.rest_length[b, None]).ravel()])


def force_error(forces, linear):
    """max |N − N_linear| / max |N_linear| (the measure of `fpm accuracy`)."""
    scale = float(np.abs(linear).max()) or 1.0
    return float(np.abs(np.asarray(forces) - linear).max()) / scale


class RunMonitor:
    """Real-time pacing plus the run's verdict (the engine's RunWatch) for the window's live run."""

    def __init__(self, session):
        self.s = session
        self.speed = 1.0
        self.debt = 0.0
        self.step_cost = None          # [s] per step, smoothed
        self._sim_seen = None
        self.ratio = 1.0               # simulated / requested time, smoothed
        self.watch = None
        self.first = None              # (status, time) of the first verdict since the last edit
        self.message, self.marked = "", []
        self.note = ""                 # "equilibrium at t = …": a verdict the live run went on from
        self._base_key = None
        self.check_key = None
        self.check = ("", [], True)
        self.balance = 0.0
        self.collapsed_now = False

    @property
    def status(self) -> str:
        """The verdict of the run now: "" while it runs (or after an edit), else one of
        completed, equilibrium, collapsed, diverged."""
        return self.watch.status if self.watch is not None and self.watch.ended else ""

    def closing_line(self) -> str:
        """`status STATUS at t = T s`, the first verdict since the last edit (`fpm view` prints
        it on closing); `status running at t = …` when the run has not ended."""
        if self.first is not None:
            return f"status {self.first[0]} at t = {self.first[1]:.6g} s"
        return f"status running at t = {self.s.sim.t:.6g} s"

    # -- baselines ------------------------------------------------------------------------------
    def _key(self):
        s = self.s
        # the user's dt (the slider), not sim.dt: the watch lowers that itself where the geometry
        # stiffens, and the run goes on
        return (id(s.model), id(s.sim), s.run.dt_fraction, s.run.fixed_dt, len(s.undo_stack), len(s.redo_stack))

    def rebase(self):
        """A new run from where the live one stands (the start, or after an edit): its watch and
        the energy balance's baseline. A diagnosis goes with it."""
        s = self.s
        s.run.arm_equilibrium()
        self.watch = RunWatch(s.sim, s.run.settings_now())
        e = s.sim.measure()
        self.base_e = e                 # the ledger at the base, for engine.run.result.balance_error
        self._base_key = self._key()
        self.first, self.message, self.marked, self.note = None, "", [], ""

    def settle(self):
        """The rebase a paused window put off (`advance`), done now: the loop calls it before an
        input's action, so the new run's watch and energy baseline start from the state the run
        stood in when it was due, as if taken then."""
        if self._key() != self._base_key:
            self.rebase()

    def go_on(self):
        """Run on past a verdict that leaves the state usable (completed, equilibrium): a new
        watch from here; the closing line keeps the first verdict."""
        first, note = self.first, self.note
        self.rebase()
        self.s.run.arm_equilibrium(False)      # at rest already: the stop would end it again at once
        self.first, self.note = first, note

    def structure(self):
        """The structure check, recomputed after every edit (model changes)."""
        m = self.s.model
        key = id(m)
        if key != self.check_key:
            self.check_key = key
            try:
                self.check = structure_check(m)
            except Exception as exc:   # noqa: BLE001 - a check that fails must not close the window
                self.check = (f"structure check failed: {exc}", [], True)
        return self.check

    # -- one frame -------------------------------------------------------------------------------
    def advance(self, frame_dt):
        """Step the live run for one frame, stopping at the watch's stops to check; returns the
        number of steps taken."""
        s = self.s
        if self._key() != self._base_key:
            # paused, the run stays where it stands until an input (which settles the rebase
            # first) or the run starting: the watch's kernels (prime, measure: ~0.5 s to build
            # from the warm cache) wait until then, off the window's first frame. A model with
            # events rebases at once (an event due at its first step changes what is drawn).
            if s.running or len(s.model.events):
                self.rebase()
        if not s.running:
            self.debt = 0.0
            return 0
        if self.watch.ended:
            if self.watch.status in ("diverged", "collapsed"):
                s.running = False
                self.debt = 0.0
                return 0
            self.go_on()                       # after completed / equilibrium the live run goes on
        dt = s.sim.dt
        want = self.speed * min(max(frame_dt, 0.0), 0.1)
        self.debt += want
        n = int(self.debt / dt)
        cap = max(1, int(SIM_BUDGET / self.step_cost)) if self.step_cost else 20
        n_run = min(n, cap, 1_000_000)
        if n_run <= 0:
            return 0
        t0 = time.perf_counter()
        done = 0
        w = self.watch
        while done < n_run and not w.ended:
            stop = w.next_stop()
            ask = min(n_run - done, stop - w.done)
            k = s.sim.advance(ask)
            w.stepped(k)
            done += k
            if s.grab is None and (w.done == stop or s.sim.reached_equilibrium):
                w.at_stop()            # the hand does work the ledger does not know: no check
            if k < ask:                # equilibrium reached inside the launch
                break
        w.guard()                      # never draw a state that is no longer finite
        wall = time.perf_counter() - t0
        warm = self._sim_seen == id(s.sim)         # a simulation's first advance compiles kernels
        self._sim_seen = id(s.sim)
        if done and warm:
            c = wall / done
            self.step_cost = c if self.step_cost is None else 0.7 * self.step_cost + 0.3 * c
        self.debt = self.debt - done * dt if n <= cap else 0.0
        if frame_dt > 0:                            # honest: against the wall clock, unclamped
            self.ratio = 0.85 * self.ratio + 0.15 * min(1.0, done * dt / (self.speed * frame_dt))
        if w.ended:
            self._verdict(w)
        else:
            self._balance()
        return done

    def _verdict(self, w):
        """A diverged or collapsed run stops (and says why); one that completed its duration or
        reached equilibrium says so and goes on live (the closing line keeps the verdict)."""
        s = self.s
        if self.first is None:
            self.first = (w.status, w.time)
        s.log.append((w.status, {"message": w.message, "t": w.time}))
        self._balance()
        if w.status in ("diverged", "collapsed"):
            s.running = False
            self.debt = 0.0
            self.message = w.message
            self.marked = w.rods_named
            self.collapsed_now = w.status == "collapsed"     # the window shows it at true scale
            return
        # the first verdict since the last edit, as the closing line states it: running on, the
        # watch judges again at later stops, and the panel said "completed at t = 3 s (the
        # scene's duration)" of a 1 s scene
        status, t = self.first
        self.note = (f"{status} at t = {t:.4g} s"
                     + (" (the scene's duration; running on)" if status == "completed" else ""))
        self.go_on()

    def _balance(self):
        """The energy balance since the last edit, by the result file's rule (engine/run/result.py)."""
        self.balance = balance_error(self.s.sim.measure(), self.base_e)

    # -- readouts ---------------------------------------------------------------------------------
    def real_time_text(self):
        if not self.s.running:
            return "paused"
        sp = f"slow motion ×{self.speed:.2g}" if self.speed < 0.999 else "real time"
        if self.ratio < 0.95:
            return f"{sp}: running at ×{self.ratio * self.speed:.2g} of real time (the machine cannot keep up)"
        return f"{sp} (×{self.speed:.2g})"

    def accuracy_text(self):
        s = self.s
        key = (id(s.model), s.effects)
        if getattr(self, "_cs_key", None) != key:        # numpy over every rod: once per edit
            self._cs_key, self._cs = key, stability.critical_dt(s.model, s.effects)
        cs = self._cs
        lim = f"{cs.dt:.3g} s" if math.isfinite(cs.dt) else "none (no rods)"
        rod = f" (rod {s.model.rod_ids[cs.rod]})" if cs.rod >= 0 else ""
        frac = f" = {s.sim.dt / cs.dt:.2f} × limit" if math.isfinite(cs.dt) else ""
        return [f"dt = {s.sim.dt:.3g} s{frac} {lim}{rod}", f"energy balance error {100 * self.balance:+.3f} %",
                self.force_text()]

    def force_text(self):
        """The rod forces against the linear solution, once the structure is at rest under its
        full loads (kinetic energy below AT_REST of the strain energy at REST_SAMPLES different
        times in a row, every load at its final value, no plastic strain); before that, what is
        waited for."""
        s = self.s
        key = (id(s.model), s.effects)
        if getattr(self, "_lin_key", None) != key:       # a dense solve: once per edit
            self._lin_key, self._rest_seen = key, []
            try:
                self._lin = linear_forces(s.model, s.effects)
            except Exception as exc:   # noqa: BLE001 - a failed solve must not close the window
                self._lin = (None, f"linear solve failed: {exc}")
        N, why = self._lin
        if N is None:
            return f"force error: no linear solution ({why})"
        m, e = s.model, s.sim.measure()
        if not np.allclose(m.external_force(s.sim.t), m.external_force(math.inf), rtol=1e-12, atol=0):
            return "force error vs linear solution: once the loads are fully on"
        if np.any(s.sim.plastic_strain() != 0):
            return "force error: no linear solution (plastic strain left in the rods)"
        still = e["kinetic"] <= AT_REST * e["strain"] and (e["strain"] > 0 or not np.abs(N).any())
        if not still:
            self._rest_seen = []
        elif s.sim.t not in self._rest_seen:
            self._rest_seen = (self._rest_seen + [s.sim.t])[-REST_SAMPLES:]
        # still at REST_SAMPLES different times (not an oscillation's turning point), or the
        # run's own equilibrium stop reached
        if len(self._rest_seen) < REST_SAMPLES and self.status != "equilibrium":
            return "force error vs linear solution: once at rest"
        if m.beams is not None:
            s.sim.refresh()             # a frame's end moments are the last refresh's (derived())
        d = s.sim.derived()
        now = member_forces(m, d["rod_force"], d.get("moment"))
        return f"force error vs linear solution {100 * force_error(now, N):.3g} % (at rest)"
