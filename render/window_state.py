"""What the window knows about the live run besides the picture: real-time pacing, the health
of the run (divergence, collapse), the structure check and the accuracy readout.

Real time: each frame advances the simulation by speed × (wall time of the last frame), in
whole steps of dt (the remainder carries over), but never spends more than SIM_BUDGET seconds
stepping; when that cap bites the indicator says how far behind real time the run is.
"""
from __future__ import annotations

import math
import time

import numpy as np

from engine import stability, statics
from engine.result import balance_error, yielded

SIM_BUDGET = 0.018        # [s] of stepping per frame at most (keeps the window responsive)
ENERGY_FACTOR = 10.0      # SPEC §1: mechanical energy above 10× the energy supplied → diverged
STRAIN_BOUND = 0.5        # a rod stretched by half its length: not a state the model means
COLLAPSE_DISP = 0.10      # SPEC §1: collapse once the largest displacement exceeds 10% of the size
CHECK_MAX = 400           # particles: above this the dense structure check would stall the window
AT_REST = 1e-6            # at rest: kinetic energy below this fraction of the strain energy ...
REST_SAMPLES = 3          # ... at this many different times in a row


def structure_check(model):
    """(message, mechanisms) with mechanisms a list of (kind, description, mode {id: [ux, uy]}).
    Uses engine.check (SPEC §6) when present; else the null space of the stiffness matrix."""
    if model.n_particles > CHECK_MAX:
        return (f"structure check not run in the window ({model.n_particles} particles > {CHECK_MAX}; "
                "use fpm check)"), [], True
    try:
        from engine.check import check_structure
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
    """(rod forces [N] of the linear solution under the full loads, "") where the linear
    solution is the answer at rest, else (None, why not): contacts, moving loads, no rods, a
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
        N = statics.solve(model)["N"]
    except statics.Mechanism:
        return None, "a mechanism"
    if np.any(N >= model.yield_tension) or np.any(-N >= model.yield_compression):
        return None, "rods yield under the full load"
    return N, ""


def force_error(forces, linear):
    """max |N − N_linear| / max |N_linear| (the measure of `fpm accuracy`)."""
    scale = float(np.abs(linear).max()) or 1.0
    return float(np.abs(np.asarray(forces) - linear).max()) / scale


class RunMonitor:
    """Real-time pacing plus divergence / collapse detection for the window's live run."""

    def __init__(self, session):
        self.s = session
        self.speed = 1.0
        self.debt = 0.0
        self.step_cost = None          # [s] per step, smoothed
        self._sim_seen = None
        self.ratio = 1.0               # simulated / requested time, smoothed
        self.status, self.message, self.marked = "", "", []
        self.first_yield = {}          # rod id → time it first sat on a limit
        self._base_key = None
        self.check_key = None
        self.check = ("", [], True)
        self.balance = 0.0
        self.collapsed_now = False
        self.diag_t, self.diag_topo = math.inf, None

    # -- baselines ------------------------------------------------------------------------------
    def _key(self):
        s = self.s
        return (id(s.model), id(s.sim), s.sim.dt, len(s.undo_stack), len(s.redo_stack))

    def _ledger(self, e):
        return (e["kinetic"] + e["strain"] + e["gravity_potential"] - e["work_loads"]
                + e["dissipated_damping"] + e["dissipated_plastic"])

    def rebase(self):
        e = self.s.sim.measure()
        self.base = (e["kinetic"] + e["strain"], e["work_loads"], e["gravity_potential"], self._ledger(e))
        self.base_e = e                 # the ledger at the base, for engine.result.balance_error
        self._base_key = self._key()
        m = self.s.model
        topo = (m.n_particles, m.n_rods)
        # a diagnosis stays until time goes back (reset, undo) or the structure itself changes;
        # a load or property edit after a collapse does not make it go away
        # (a divergence goes with any edit: the user is changing what made it diverge)
        if self.s.sim.t < self.diag_t - 1e-12 or topo != self.diag_topo or self.status == "diverged":
            self.status, self.message, self.marked = "", "", []
            self.first_yield = {}
            self.diag_t = math.inf
        self.diag_topo = topo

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
        """Step the live run for one frame; returns the number of steps taken."""
        s = self.s
        if self._key() != self._base_key:
            self.rebase()
        if not s.running or self.status == "diverged":
            self.debt = 0.0
            return 0
        dt = s.sim.dt
        want = self.speed * min(max(frame_dt, 0.0), 0.1)
        self.debt += want
        n = int(self.debt / dt)
        cap = max(1, int(SIM_BUDGET / self.step_cost)) if self.step_cost else 20
        n_run = min(n, cap, 1_000_000)
        if n_run <= 0:
            return 0
        saved = s.state()
        t0 = time.perf_counter()
        done = s.sim.advance(n_run)
        wall = time.perf_counter() - t0
        warm = self._sim_seen == id(s.sim)         # a simulation's first advance compiles kernels
        self._sim_seen = id(s.sim)
        if done and warm:
            c = wall / done
            self.step_cost = c if self.step_cost is None else 0.7 * self.step_cost + 0.3 * c
        self.debt = self.debt - done * dt if n <= cap else 0.0
        if frame_dt > 0:                            # honest: against the wall clock, unclamped
            self.ratio = 0.85 * self.ratio + 0.15 * min(1.0, done * dt / (self.speed * frame_dt))
        self._health(saved)
        return done

    def _health(self, saved):
        s, m = self.s, self.s.model
        if s.grab is not None:          # the hand does work the ledger does not know
            return
        e = s.sim.measure()
        mech0, work0, pot0, self_led0 = self.base
        mech = e["kinetic"] + e["strain"]
        supplied = mech0 + (e["work_loads"] - work0) - (e["gravity_potential"] - pot0)
        finite = all(math.isfinite(v) for v in (mech, e["max_displacement"], supplied))
        reason = None
        if not finite:
            s.sim.set_state(saved)
            reason = f"the state became non-finite near t = {s.sim.t:.4g} s"
        elif mech > ENERGY_FACTOR * max(supplied, 0.0) + 1e-9:
            reason = (f"mechanical energy {mech:.3g} J exceeds {ENERGY_FACTOR:g}× the energy supplied "
                      f"({supplied:.3g} J) at t = {s.sim.t:.4g} s")
        elif e["max_strain"] > STRAIN_BOUND:
            reason = f"a rod's strain reached {e['max_strain']:.2g} at t = {s.sim.t:.4g} s"
        if reason:
            st = s.state() if finite else saved
            self.status = "diverged"
            self.message = stability.diagnose(m, s.effects, s.sim.dt, s.integrator, st, reason,
                                              strain_bound=e["max_strain"] > STRAIN_BOUND if finite else False)
            cs = stability.critical_dt(m, s.effects)
            self.marked = [cs.rod] if cs.rod >= 0 else []
            s.running = False
            self.diag_t = s.sim.t
            s.log.append(("diverged", {"message": self.message}))
            return
        self.balance = balance_error(e, self.base_e)     # the result file's rule (engine/result.py)
        has_limits = np.isfinite(m.yield_tension).any() or np.isfinite(m.yield_compression).any()
        if m.n_rods and has_limits and self.status != "collapsed":    # elastic: no collapse to find
            self._collapse(e)

    def _collapse(self, e):
        s, m = self.s, self.s.model
        yl = yielded(m, s.sim.derived()["rod_force"])
        for r in np.flatnonzero(yl):
            self.first_yield.setdefault(m.rod_ids[r], s.sim.t)
        size = float(np.ptp(m.x0, axis=0).max()) if m.n_particles > 1 else 1.0
        if not yl.any() or e["max_displacement"] <= COLLAPSE_DISP * size:
            return
        keep = np.flatnonzero(~yl)
        if m.n_particles > CHECK_MAX:
            return
        try:
            statics.solve(m, rods=keep)
            return                      # the rods left still carry the load: not a mechanism
        except statics.Mechanism:
            pass
        order = sorted(self.first_yield, key=self.first_yield.get)
        self.status = "collapsed"
        self.message = (f"collapsed at t = {s.sim.t:.3f} s: rods {', '.join(order)} yielded (in this order) "
                        "and the rest is a mechanism under the loads")
        self.marked = [m.rod_ids.index(r) for r in order]
        self.collapsed_now = True          # the window shows it at true scale
        self.diag_t = s.sim.t
        s.running = False
        s.log.append(("collapsed", {"message": self.message, "rods": order}))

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
        # still at REST_SAMPLES different times: not an oscillation's turning point
        if len(self._rest_seen) < REST_SAMPLES:
            return "force error vs linear solution: once at rest"
        return f"force error vs linear solution {100 * force_error(s.sim.derived()['rod_force'], N):.3g} % (at rest)"
