"""The finite particle method in Taichi: a model uploaded to device fields, advanced step by step.

    plan     engine/core/plan.py      every compile-time choice (layout, effects, integrator, dim), frozen
    device   engine/core/device.py    the fields, grouped (particles, rods, loads, state, ledgers, …)
    step     engine/core/stages.py    the step as a list of named loops built from the plan
    kernels  engine/core/kernels/     the stage functions (forces, contacts) and engine/core/integrators.py

`Simulation` ties them together: it uploads the model and state, launches the step (many steps
in one launch in the fused layout, one launch per step in the parallel ones), and reads results
back. Rods are held sorted by their first node (better locality for every layout, and the rods a
particle begins are one contiguous run); `rod_order` maps them back to the model's numbering on
the way in and out. The caller picks the Taichi backend (`ti.init`); nothing here initialises Taichi.
"""

from collections import Counter

import numpy as np
import taichi as ti

from engine.core import stages, team
from engine.core.device import Device
from engine.model.effects import infer_effects
from engine.core.kernels import beams as beam_kernels, contacts, forces
from engine.model.model import State
from engine.core.plan import choose_plan
from engine.core.upload import Batch, read

def reference_origin(x0):
    """The origin of the engine's coordinates: the centre of the model's bounding box, rounded to
    a multiple of the power of two at least its size, so that x0 − origin is exact and a model's
    engine coordinates are at most about its size wherever it sits (at absolute positions of
    1e4 m one ulp is 1.8e-12 m: the steps' updates round away and the equilibrium residual
    freezes). A model whose centre lies within half that power of two of 0 (every shipped scene)
    keeps the origin 0: bit for bit as before."""
    x0 = np.asarray(x0, float)
    if len(x0) == 0:
        return np.zeros(x0.shape[1] if x0.ndim == 2 else 2)
    lo, hi = x0.min(axis=0), x0.max(axis=0)
    size = float((hi - lo).max())
    if not size > 0:
        size = float(np.abs(x0).max()) or 1.0
    grid = 2.0 ** np.ceil(np.log2(size))
    return np.round(0.5 * (lo + hi) / grid) * grid + 0.0      # + 0.0: no −0


REMOVED_ROW = (np.inf, np.inf, 0.0, 0.0, 0.0)   # a removed rod's material row: no stiffness,
                                                # no damping, no yield (docs/dynamics.md)


def material_rows(model, order, dtype=np.float64):
    """The rods' material rows (εt = Fy_t/EA, εc = Fy_c/EA, EA, C, cable) in the given rod order,
    and, for the parallel layouts' shared table, the distinct rows, each rod's row index and the
    index of REMOVED_ROW (held in the table of a model with events, −1 otherwise: a removal then
    points the rod at it). A cable (tension only) has εc = inf: it never yields in compression."""
    if not model.n_rods:
        rows = np.zeros((0, 5), dtype)
        return rows, rows, np.zeros(0, np.int32), -1
    t = getattr(model, "tension_only", None)
    cable = np.zeros(model.n_rods, bool) if t is None else np.asarray(t, bool)
    events = bool(getattr(model, "events", ()))
    with np.errstate(divide="ignore", invalid="ignore"):
        eps_c = np.where(cable, np.inf, model.yield_compression / model.EA)
    rows = np.stack([(model.yield_tension / model.EA)[order], eps_c[order],
                     model.EA[order], model.damping[order], cable[order].astype(float)],
                    axis=1).astype(dtype)
    src = np.vstack([rows, np.array([REMOVED_ROW], dtype)]) if events else rows
    table, index = np.unique(src, axis=0, return_inverse=True)
    index = index.reshape(-1).astype(np.int32)
    removed = int(index[-1]) if events else -1
    return rows, table, index[:len(rows)], removed


def _pad(a, n, fill=0):
    a = np.asarray(a)
    out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
    out[: len(a)] = a
    return out


@ti.data_oriented
class Simulation:
    """A model uploaded to Taichi fields, with its state, advanced by `advance(n)`."""

    def __init__(self, model, effects=None, integrator="verlet", precision="f64",
                 dt=1e-4, stop_equilibrium=False, layout="auto", capacity=None, static=False,
                 team=None):
        effects = effects if isinstance(effects, frozenset) else infer_effects(model, effects)
        cap = capacity or {}
        self.plan = P = choose_plan(model, effects, integrator, precision, layout, stop_equilibrium,
                                    static, cap, team=team)
        self.model = model
        self.effects = P.effects
        self.integrator_name = integrator
        self.precision = precision
        self.np_real = np.float64 if precision == "f64" else np.float32
        self.layout = P.layout
        self.dt = float(dt)
        self.t = 0.0
        self.caps = {"particles": max(1, cap.get("particles", model.n_particles)),
                     "rods": max(1, cap.get("rods", model.n_rods)),
                     "loads": max(1, cap.get("loads", model.n_loads)),
                     "schedule": max(1, cap.get("schedule", len(model.sched_t))),
                     "moving": max(1, cap.get("moving", model.n_moving)),
                     "path": max(2, cap.get("path", len(model.path_node)))}
        # rows of the material table: one per rod on the serial layout; the distinct ones (and
        # room for `capacity["materials"]`) on the parallel layouts
        self.caps["materials"] = (max(1, cap.get("materials", 0), self._n_materials(model))
                                  if P.shared_materials else self.caps["rods"])
        self.d = Device(P, self.caps)
        if P.beams:
            self.d.bm = beam_kernels.BeamFields(P, self.caps)
        self._loops = tuple(stages.step_loops(P))
        self._loops_after_opening = tuple(stages.step_loops(P, opening_done=True))
        self._prime_loops = tuple(stages.force_loops(P, "prime")) if P.has_forces else ()
        self._refresh_loops = tuple(stages.force_loops(P, "refresh")) if P.has_forces else ()
        self.passes = stages.passes(P)
        # the team launch runs the step loops' gather pass with its options (engine/core/team.py)
        self._team_gather_opt = next((lp.opt for lp in self._loops if lp.run is forces.gather_loop), None)
        self.launches = Counter()   # kernel name → launches from Python
        self.steps_taken = 0
        self.origin = np.zeros(P.dim)  # x, x0 and the walls are held relative to it (upload_model)
        self.released_energy = 0.0     # strain energy the removed rods held [J] (remove_rods)
        # the constants and the initial state in one launch; the fields are new, so zero: what is
        # zero, byte for byte, is not copied (fewer fields in the kernel, less for Taichi to load)
        batch = Batch(skip_zeros=True)
        self.upload_model(model, batch)
        self.set_state(model.state(), batch)

    @property
    def capacity(self):
        return dict(self.caps)

    def fits(self, model) -> bool:
        """Whether `model` fits this simulation's capacity (then upload_model takes it, with no
        recompilation)."""
        c = self.caps
        return (model.n_particles <= c["particles"] and model.n_rods <= c["rods"]
                and model.n_loads <= c["loads"] and len(model.sched_t) <= c["schedule"]
                and model.n_moving <= c["moving"] and len(model.path_node) <= c["path"]
                and int(getattr(model, "dim", 2)) == self.plan.dim
                and (self.plan.has_cables or getattr(model, "tension_only", None) is None
                     or not np.any(model.tension_only))
                and (getattr(model, "beams", None) is not None) == self.plan.beams
                and (not self.plan.shared_materials or self._n_materials(model) <= c["materials"]))

    def _n_materials(self, model) -> int:
        return len(self._materials(model)[2])

    def _materials(self, model):
        """(rod order, material_rows(...)) of `model`, kept for the last model asked: building a
        simulation asks three times (capacity, fits, upload), a 1e6-rod np.unique costs ~0.3 s."""
        if getattr(self, "_mat_model", None) is not model:
            nodes = model.rod_nodes
            order = np.lexsort((nodes[:, 1], nodes[:, 0])) if model.n_rods else np.zeros(0, int)
            self._mat_model, self._mat = model, (order,) + material_rows(model, order, self.np_real)
        return self._mat

    # ---------------------------------------------------------------------------------------
    def upload_model(self, model, batch=None):
        """(Re)load the constant data; used at start and by live edits (no recompilation).
        `batch`: queue the arrays there for the caller to copy (with the state: set_state)."""
        P, caps = self.plan, self.caps
        if not self.fits(model):
            raise ValueError("model exceeds the simulation's capacity (or has another dimension)")
        self.model = model
        own = batch is None
        batch = Batch() if own else batch    # the arrays, copied in one launch at the end
        put = batch.put
        d, r = self.d, self.np_real
        N, R, L = caps["particles"], caps["rods"], caps["loads"]
        self._rebase(reference_origin(model.x0))
        d.ctl.n_particles[None] = model.n_particles
        d.ctl.n_rods[None] = model.n_rods if P.has_rods else 0
        d.ctl.n_loads[None] = model.n_loads if P.has_loads else 0
        pt = d.pt
        put(pt.mass, _pad(model.mass.astype(r), N))
        with np.errstate(divide="ignore"):
            inv = np.where(model.mass > 0, 1.0 / np.where(model.mass > 0, model.mass, 1), 0.0)
        put(pt.inv_mass, _pad(inv.astype(r), N))
        put(pt.fixed, _pad(model.support.astype(np.int32), N))
        put(d.out.reaction, np.zeros((N, P.dim), r))          # (in the batch: no fill kernel)
        put(pt.x0, _pad(self._to_engine(model.x0).astype(r), N))
        rods, nodes = d.rods, model.rod_nodes
        o, rows, table, index, self._removed_row = self._materials(model)
        self.rod_order = o
        self.removed = np.zeros(model.n_rods, bool)     # by remove_rods (events), model order
        put(rods.i, _pad(nodes[o, 0].astype(np.int32), R))
        put(rods.j, _pad(nodes[o, 1].astype(np.int32), R))
        put(rods.L0, _pad(model.rest_length[o].astype(r), R, 1))
        put(rods.inv_L0, _pad((1.0 / model.rest_length[o]).astype(r), R, 1))
        # the material rows in rod order; the parallel layouts keep the distinct ones (the same
        # values, so bit-identical results) and each rod's row index
        if P.shared_materials:
            rows = table
            put(rods.mat, _pad(index, R))
        for k, (field, fill) in enumerate(((rods.eps_t, np.inf), (rods.eps_c, np.inf), (rods.EA, 1), (rods.C, 0))):
            put(field, _pad(np.ascontiguousarray(rows[:, k]), caps["materials"], fill))
        if P.has_cables:
            put(rods.tension_only, _pad(rows[:, 4].astype(np.int32), caps["materials"]))
        first, second = nodes[o, 0], nodes[o, 1]
        csr = lambda ends: np.concatenate([[0], np.cumsum(np.bincount(ends, minlength=N))]).astype(np.int32)
        put(rods.begin, csr(first))
        put(rods.end_start, csr(second))
        put(rods.adj_end, _pad(np.argsort(second, kind="stable").astype(np.int32), R))
        ld = d.loads
        put(ld.node, _pad(model.load_node, L))
        put(ld.force, _pad(model.load_force.astype(r), L))
        put(ld.ramp, _pad(model.load_ramp, L))
        put(ld.sched_start, _pad(np.maximum(model.load_sched_start, 0), L))
        put(ld.sched_len, _pad(model.load_sched_len, L))
        put(ld.sched_t, _pad(model.sched_t, caps["schedule"]))
        put(ld.sched_f, _pad(model.sched_f, caps["schedule"]))
        self.upload_moving_loads(model, batch)
        if P.beams:
            beam_kernels.upload(self, model, batch)
        d.ctl.gravity[None] = model.gravity.astype(r) if P.has_gravity else np.zeros(P.dim, r)
        if P.static and P.has_gravity:
            body = model.mass if model.body_mass is None else model.body_mass   # relaxation_model
            put(pt.weight, _pad((body[:, None] * model.gravity[None, :]).astype(r), N))
        d.ctl.settle_time[None] = model.settle_time
        if P.has_collisions or P.has_walls:
            put(pt.radius, _pad(model.radius.astype(r), N))
        cs = d.cs
        if P.has_collisions:
            coll = np.flatnonzero(model.radius > 0).astype(np.int32)
            put(cs.idx, _pad(coll, N))
            cs.n[None] = len(coll)
            w = np.where(model.support.any(axis=1), 0.0, inv)
            put(cs.w, _pad(w.astype(r), N))
            # cells at least as large as the widest candidate distance: 2·r_max·(1 + margin)
            cs.h_min[None] = 2.0 * float(model.radius.max()) * (1 + cs.margin) if len(coll) else 1.0
            put(cs.bb, np.array([1e30] * P.dim + [-1e30] * P.dim, r))
            cs.restitution[None] = model.restitution
            cs.max_sweeps[None] = Device.CONTACT_SWEEPS
        if P.has_walls:
            w = model.walls
            cs.wall_e[None] = w["restitution"]
            o_ = self.origin
            cs.wall_ground[None] = w["ground"] - o_[-1] if w.get("ground") is not None else -1e30
            box = (np.subtract(w["box"], np.concatenate([o_, o_])) if w.get("box") is not None
                   else np.array([-1e30] * P.dim + [1e30] * P.dim))
            put(cs.wall_box, np.asarray(box, r))
        if own:                   # (else set_state flushes the batch and syncs)
            batch.flush()
            self._sync_work_points()
        self._primed = False
        self._rod_force_fresh = False

    def upload_moving_loads(self, model, batch=None):
        """The moving loads' tables (docs/scene-format.md); the loads stage loops over them after the fixed
        loads (a run-time count: a live session adds one without recompiling)."""
        M, PP, ld, on = self.caps["moving"], self.caps["path"], self.d.loads, self.plan.has_loads
        own = batch is None
        batch = batch or Batch()
        put = batch.put
        self.d.ctl.n_moving[None] = model.n_moving if on else 0
        self.d.ctl.n_path[None] = len(model.path_node) if on else 0
        put(ld.move_force, _pad(model.move_force.astype(self.np_real), M))
        put(ld.move_speed, _pad(model.move_speed, M, 1.0))
        put(ld.move_start, _pad(model.move_start, M))
        put(ld.move_ramp, _pad(model.move_ramp, M))
        put(ld.move_sched_start, _pad(np.maximum(model.move_sched_start, 0).astype(np.int32), M))
        put(ld.move_sched_len, _pad(model.move_sched_len.astype(np.int32), M))
        put(ld.move_path_start, _pad(model.move_path_start.astype(np.int32), M))
        put(ld.move_path_len, _pad(model.move_path_len.astype(np.int32), M))
        put(ld.path_node, _pad(model.path_node.astype(np.int32), PP))
        put(ld.path_s, _pad(model.path_s, PP))
        if own:                   # (within upload_model, its own flush and sync follow)
            batch.flush()
            self._sync_work_points()

    def _rebase(self, origin):
        """Move the engine's frame to a new origin, carrying the positions held (live edits)."""
        if np.array_equal(origin, self.origin):
            return
        shift = (self.origin - origin).astype(self.np_real)
        for fld in (self.d.st.x, getattr(self.d.st, "x_prev", None)):
            if fld is not None:
                fld.from_numpy(fld.to_numpy() + shift)
        self.origin = origin

    def _to_engine(self, x):
        return x - self.origin if self.origin.any() else x

    def set_state(self, state, batch=None):
        """The state's positions, velocities and plastic strains (and a = 0) in one launch
        (with what `batch` holds already: upload_model's arrays)."""
        r, st = self.np_real, self.d.st
        N, R = self.caps["particles"], self.caps["rods"]
        xe = self._to_engine(state.x)
        batch = Batch() if batch is None else batch
        batch.put(st.x, _pad(xe.astype(r), N))
        batch.put(st.v, _pad(state.v.astype(r), N))
        batch.put(st.eps_p, _pad(state.eps_p[self.rod_order].astype(r), R))
        if self.plan.has_collisions:
            batch.put(st.x_prev, _pad(xe.astype(r), N))
        batch.put(st.a, np.zeros((N, self.plan.dim), r))     # _after_state_change's a = 0
        batch.flush()
        if self.plan.beams:
            beam_kernels.set_state(self, state)
        self.t = float(state.t)
        self._after_state_change(a_zeroed=True)

    def refill(self, model, dt):
        """Start again as a fresh simulation of `model` would (engine/core/pool.py): its constants,
        its initial state, empty ledgers, dt, no equilibrium threshold, the counters at 0."""
        self.dt = dt
        self.upload_model(model)
        self.set_state(model.state())
        self.reset_ledgers()
        self.set_equilibrium_threshold(0.0)
        self.steps_taken = 0
        self.launches.clear()
        vars(self).pop("increment_plan", None)   # a static run's plan belongs to its model

    def _after_state_change(self, a_zeroed=False):
        if not a_zeroed:
            self.d.st.a.fill(0)
        self._sync_work_points()
        self._primed = False
        self._rod_force_fresh = False
        self.d.ctl.eq_count[None] = 0
        self.d.ctl.stop_flag[None] = 0

    def get_state(self):
        """The state in the model's frame and rod order: x, v and εp copied out in one launch."""
        n, st = self.model.n_particles, self.d.st
        x, v, eps_p = read(self._readback(), (0, 1, 2))[:3]
        x = x[:n].astype(float)
        if self.origin.any():
            x += self.origin
        return State(x=x, v=v[:n].astype(float), eps_p=self._model_order(eps_p[:self.model.n_rods]),
                     t=self.t, rot=beam_kernels.get_state(self) if self.plan.beams else None)

    def _readback(self):
        """The fields get_state and derived copy out, one set: one readback kernel for both."""
        st, out = self.d.st, self.d.out
        return (st.x, st.v, st.eps_p, out.reaction, out.rod_force)

    def plastic_strain(self):
        """Plastic strain per rod in the model's order [-], (n_rods,): one copy of one field."""
        return self._model_order(self.d.st.eps_p.to_numpy()[:self.model.n_rods])

    def _model_order(self, rod_values):
        """Per-rod values from the engine's order (sorted by first node) to the model's."""
        out = np.empty(len(rod_values), float)
        out[self.rod_order] = rod_values
        return out

    @property
    def t(self):
        """Time [s] = the state's time + steps taken since × dt: a step's time depends on its index
        only, never on how the steps were chunked into launches (an accumulated sum would)."""
        return self._t_base + self._k * self._dt

    @t.setter
    def t(self, value):
        self._t_base, self._k = float(value), 0

    @property
    def dt(self):
        return self._dt

    @dt.setter
    def dt(self, value):
        if hasattr(self, "_k"):
            self._t_base, self._k = self.t, 0
        self._dt = float(value)

    def reset_ledgers(self):
        self.released_energy = 0.0
        led = self.d.led
        led.work_loads[None] = 0.0
        led.diss_damping.fill(0)
        led.diss_plastic.fill(0)
        if self.plan.beams:
            beam_kernels.reset_ledgers(self)
        if hasattr(led, "diss_contacts"):
            led.diss_contacts.fill(0)

    def snapshot(self):
        """The integrated state and ledgers, raw (engine order), for `restore`: what a divergence
        check keeps to bring back the last finite state."""
        st, led = self.d.st, self.d.led
        snap = {"x": st.x.to_numpy(), "v": st.v.to_numpy(), "eps_p": st.eps_p.to_numpy(),
                "t": (self._t_base, self._k), "work_loads": float(led.work_loads[None]),
                "diss_damping": led.diss_damping.to_numpy(), "diss_plastic": led.diss_plastic.to_numpy(),
                "beams": beam_kernels.snapshot(self) if self.plan.beams else None}
        if hasattr(led, "diss_contacts"):
            snap["diss_contacts"] = led.diss_contacts.to_numpy()
        return snap

    def displace(self, du):
        """Move the particles by du [m] (N, dim) and stop them, in the engine's frame (no round
        trip through absolute coordinates: a model far from the origin keeps its digits)."""
        n, st = self.model.n_particles, self.d.st
        x = st.x.to_numpy()
        x[:n] += np.asarray(du, float).astype(self.np_real)
        st.x.from_numpy(x)
        st.v.fill(0)
        if self.plan.has_collisions:
            st.x_prev.from_numpy(x)
        self._after_state_change()

    def restore(self, snap):
        st, led = self.d.st, self.d.led
        st.x.from_numpy(snap["x"])
        st.v.from_numpy(snap["v"])
        st.eps_p.from_numpy(snap["eps_p"])
        if self.plan.has_collisions:
            st.x_prev.from_numpy(snap["x"])
        self._t_base, self._k = snap["t"]
        led.work_loads[None] = snap["work_loads"]
        led.diss_damping.from_numpy(snap["diss_damping"])
        led.diss_plastic.from_numpy(snap["diss_plastic"])
        if self.plan.beams:
            beam_kernels.restore(self, snap["beams"])
        if "diss_contacts" in snap:
            led.diss_contacts.from_numpy(snap["diss_contacts"])
        self._after_state_change()

    # -- the step -----------------------------------------------------------------------------
    @ti.func
    def _step(self, t, dt, loops: ti.template(), drift_next):
        """One step starting at time t: the plan's loops in order; forces are evaluated at
        t + dt after an opening (Verlet), else at t."""
        if ti.static(self.plan.integrator.forces_after_opening):
            stages.run_loops(self.plan, self.d, loops, t + dt, dt, drift_next)
        else:
            stages.run_loops(self.plan, self.d, loops, t, dt, drift_next)

    @ti.kernel
    def _advance_fused(self, nsub: ti.i32, t_base: ti.f64, k0: ti.f64, dt: ti.f64):
        """nsub steps; step s starts at t_base + (k0 + s)·dt (its index, not a running sum)."""
        self.d.ctl.steps_done[None] = 0
        ti.loop_config(serialize=True)
        for s in range(nsub):
            if self.d.ctl.stop_flag[None] == 0:
                self._step(t_base + (k0 + ti.cast(s, ti.f64)) * dt, dt, self._loops, 0)
                self.d.ctl.steps_done[None] += 1

    @ti.kernel
    def _advance_team(self, nsub: ti.i32, t_base: ti.f64, k0: ti.f64, dt: ti.f64, alone: ti.i32,
                      zero: ti.i32):
        """nsub steps in one launch, on the plan's team of workers (engine/core/team.py)."""
        team.advance(self.plan, self.d, self._team_gather_opt, nsub, t_base, k0, dt, alone, zero)

    @ti.kernel
    def _advance_one(self, t: ti.f64, dt: ti.f64, opening_done: ti.template(), drift_next: ti.i32):
        if ti.static(opening_done):
            self._step(t, dt, self._loops_after_opening, drift_next)
        else:
            self._step(t, dt, self._loops, drift_next)

    @ti.func
    def _forces_once(self, t, loops: ti.template()):
        """A force evaluation outside the step, serial in the fused layout (as its step)."""
        if ti.static(self.plan.fused):
            ti.loop_config(serialize=True)
            for _ in range(1):
                stages.run_loops(self.plan, self.d, loops, t, 0.0, 0)
        else:
            stages.run_loops(self.plan, self.d, loops, t, 0.0, 0)

    def _sync_work_points(self):
        """f32: the loads' points of the last force evaluation are where their particles are now
        (a new state, a moved frame or changed loads do no work; forces.work_of)."""
        if self.plan.precision == "f32" and self.plan.has_loads:
            self._sync_work_points_kernel()

    @ti.kernel
    def _sync_work_points_kernel(self):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for k in range(self.d.ctl.n_loads[None]):
                self.d.loads.x_eval[k] = self.d.st.x[self.d.loads.node[k]]
            for p in range(self.d.ctl.n_path[None]):
                self.d.loads.path_x_eval[p] = self.d.st.x[self.d.loads.path_node[p]]

    @ti.kernel
    def _eval_forces(self, t: ti.f64):
        """Forces, reactions and rod forces at the current state; writes no state."""
        self._forces_once(t, self._refresh_loops)

    @ti.kernel
    def _prime(self, t: ti.f64):
        """Accelerations at the current state (velocity Verlet needs a_n before its first kick)."""
        self._forces_once(t, self._prime_loops)

    @ti.kernel
    def _rod_forces_now(self):
        """rod_force = EA(ε − εp) at the current state (the steps do not store it)."""
        for r in range(self.d.ctl.n_rods[None]):
            forces.rod_axial(self.plan, self.d.rods, self.d.st, self.d.out, r, False, True)

    @ti.kernel
    def _measure(self):
        """energy[0] kinetic, [1] strain, [2] gravity potential relative to x0 [J], [3] max |x − x0| [m],
        [4] max |ε| over the rods [-], [5] Σ|x − x0|² [m²] (a finiteness witness), [6] work of
        the loads, [7] damping, [8] plastic and [9] contact dissipation [J]. Sums by fixed blocks, the blocks
        then summed in order: the same bits whatever the thread count or timing."""
        measure(self.plan, self.d.ctl, self.d.pt, self.d.rods, self.d.st, self.d.led)

    @ti.kernel
    def _broad_phase(self):
        contacts.build_grid(self.plan, self.d.st, self.d.pt, self.d.cs)
        contacts.find_pairs(self.plan, self.d.rods, self.d.cs)

    def contact_pairs(self, sort=True):
        """(P, 2) sorted index pairs (i < j) the grid broad phase finds at the current positions;
        `sort=False`: the pairs as found, in the order the contact sweeps take them."""
        self._broad_phase()
        cs = self.d.cs
        n = min(int(cs.n_pairs[None]), cs.pair_capacity)
        i, j = cs.pair_i.to_numpy()[:n], cs.pair_j.to_numpy()[:n]
        if not sort:
            return np.stack([i, j], axis=1)
        pairs = np.sort(np.stack([i, j], axis=1), axis=1)
        return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]

    # -- driver -------------------------------------------------------------------------------
    def set_equilibrium_threshold(self, value):
        """The residual [N] under which `stop: equilibrium` counts steps (negative: never); the
        count starts again."""
        ctl = self.d.ctl
        ctl.eq_threshold[None] = float(value)
        ctl.eq_count[None] = 0
        ctl.stop_flag[None] = 0

    def set_load_level(self, value):
        """Static mode: the factor on every external force for the next load increment; restarts
        the equilibrium count and the kinetic-energy peak detection."""
        ctl = self.d.ctl
        ctl.load_level[None] = float(value)
        ctl.eq_count[None] = 0
        ctl.stop_flag[None] = 0
        ctl.ke_prev[None] = 0.0

    @property
    def residual(self) -> float:
        """max |f| over free components at the last force evaluation [N] (tracked runs only)."""
        return float(self.d.ctl.residual[None])

    def prime(self, again=False):
        """One force evaluation that writes the accelerations (and the plastic strains)."""
        if again or not self._primed:
            if self.plan.has_forces:
                self._prime(self.t)
                self.launches["prime"] += 1
            self._primed = True
            self._rod_force_fresh = False

    def advance(self, n: int) -> int:
        """Take up to n steps; returns how many were taken (fewer when equilibrium was reached)."""
        if n <= 0:
            return 0
        self.prime()
        ctl = self.d.ctl
        if self.plan.fused:
            self._advance_fused(n, self._t_base, float(self._k), self._dt)
            self.launches["advance_fused"] += 1
            done = int(ctl.steps_done[None])
        elif self.plan.team:
            size = self.model.n_particles + self.model.n_rods
            self._advance_team(n, self._t_base, float(self._k), self._dt, int(n * size < team.WORK), 0)
            self.launches["advance_team"] += 1
            done = n
        else:
            done = 0
            m, more = self.plan.merge_opening, int(self.plan.a_per_block)
            for k in range(n):
                self._advance_one(self._t_base + (self._k + done) * self._dt, self._dt,
                                  bool(m and k > 0), more * (k < n - 1))
                done += 1
                if self.plan.track_residual and ctl.stop_flag[None]:
                    break
            self.launches["advance_one"] += done
        self._k += done
        self.steps_taken += done
        self._rod_force_fresh = False
        return done

    def memory_bytes(self) -> int:
        """Bytes held in this simulation's Taichi fields (for `fpm bench`)."""
        return self.d.memory_bytes()

    @property
    def reached_equilibrium(self) -> bool:
        return bool(self.d.ctl.stop_flag[None])

    def refresh(self):
        """Update forces, reactions and rod forces for the current state (for results/drawing)."""
        if self.plan.has_forces:
            self._eval_forces(self.t)
            self.launches["eval_forces"] += 1
        self._rod_force_fresh = True

    def measure(self) -> dict:
        """The energy ledger and the divergence witnesses: one kernel, one small copy."""
        self._measure()
        self.launches["measure"] += 1
        e = self.d.led.energy.to_numpy()
        out = {"kinetic": float(e[0]), "strain": float(e[1]), "gravity_potential": float(e[2]),
               "max_displacement": float(e[3]), "max_strain": float(e[4]),
               "sum_displacement2": float(e[5]), "work_loads": float(e[6]),
               "dissipated_damping": float(e[7]), "dissipated_plastic": float(e[8]),
               "dissipated_contacts": float(e[9]), "dissipated_removal": self.released_energy}
        return beam_kernels.add_energy(self, out) if self.plan.beams else out

    def remove_rods(self, rods):
        """Sudden member loss (docs/dynamics.md): the rods (model indices) carry no force and no
        damping from the next force evaluation on; they stay in the model (their geometry and
        plastic strain are still reported). The strain energy they held leaves the structure
        with them: `released_energy` (the energy ledger's `dissipated_removal`). Verlet's
        accelerations are evaluated again before the next step (`prime`)."""
        rods = [int(r) for r in rods if not self.removed[int(r)]]
        if not rods:
            return
        P, d = self.plan, self.d.rods
        if P.shared_materials and self._removed_row < 0:
            raise ValueError("this simulation's material table has no row for a removed rod "
                             "(build it from a model with events)")
        where = np.empty(len(self.rod_order), np.int64)
        where[self.rod_order] = np.arange(len(self.rod_order))      # model index → engine index
        before = self.measure()["strain"]
        for r in rods:
            k = int(where[r])
            if P.shared_materials:
                d.mat[k] = self._removed_row
            else:                 # the serial layout's row is the rod's own
                d.eps_t[k], d.eps_c[k], d.EA[k], d.C[k] = REMOVED_ROW[:4]
                if P.has_cables:
                    d.tension_only[k] = 0
            self.removed[r] = True
        if P.beams:                   # a removed beam bends no more either
            beam_kernels.remove(self, [int(where[r]) for r in rods])
        self.released_energy += before - self.measure()["strain"]
        self._primed = False
        self._rod_force_fresh = False

    def derived(self) -> dict:
        """Reactions [N] (N, dim) from the last force evaluation and rod forces [N] (R,) at the
        current state (the same as the last evaluation's, computed on demand)."""
        n, nr = self.model.n_particles, self.model.n_rods
        if self.plan.has_rods and not self._rod_force_fresh:
            self._rod_forces_now()        # EA(ε − εp) at the current state: what the last step used
            self.launches["rod_forces_now"] += 1
            self._rod_force_fresh = True
        want = (3, 4) if self.plan.has_rods else (3,)      # both copied out in one launch
        reaction, rod_force = read(self._readback(), want)[3:]
        rf = self._model_order(rod_force[:nr]) if self.plan.has_rods else np.zeros(nr)
        rf[self.removed] = 0.0            # (a removed rod's 0·ε may be −0)
        out = {"reaction": reaction[:n].astype(float), "rod_force": rf,
               "removed": self.removed.copy()}
        if self.plan.beams:
            out.update(beam_kernels.derived(self))
        return out


@ti.func
def measure(P: ti.template(), ctl: ti.template(), pt: ti.template(), rods: ti.template(),
            st: ti.template(), led: ti.template()):
    """The body of Simulation._measure (see there)."""
    for k in ti.static(range(10)):
        led.energy[k] = 0.0
    B = ti.static(P.measure_block)
    n, nr = ctl.n_particles[None], ctl.n_rods[None]
    for b in range((n + B - 1) // B):
        kin, pot, d2, dmax = ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64)
        for i in range(b * B, ti.min(b * B + B, n)):
            v = ti.cast(st.v[i], ti.f64)
            du = ti.cast(st.x[i] - pt.x0[i], ti.f64)
            m = ti.cast(pt.mass[i], ti.f64)
            kin += 0.5 * m * v.dot(v)
            if ti.static(P.static and P.has_gravity):
                pot -= ti.cast(pt.weight[i], ti.f64).dot(du)    # the physical weight
            else:
                pot -= m * ti.cast(ctl.gravity[None], ti.f64).dot(du)
            d2 += du.dot(du)
            dmax = ti.max(dmax, du.dot(du))
        led.energy_blk[4 * b] = kin
        led.energy_blk[4 * b + 1] = pot
        led.energy_blk[4 * b + 2] = d2
        ti.atomic_max(led.energy[3], ti.sqrt(dmax))
    for b in range((nr + B - 1) // B):
        strain, emax = ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64)
        for r in range(b * B, ti.min(b * B + B, nr)):
            dx = ti.cast(st.x[rods.j[r]] - st.x[rods.i[r]], ti.f64)
            L0 = ti.cast(rods.L0[r], ti.f64)
            eps = (ti.sqrt(dx.dot(dx)) - L0) / L0
            el = eps - ti.cast(st.eps_p[r], ti.f64)
            m = forces.material_of(P, rods, r)
            if ti.static(P.has_cables):
                el = forces.cable_strain(rods, m, el)      # a slack cable holds no energy
            strain += 0.5 * ti.cast(rods.EA[m], ti.f64) * L0 * el * el
            emax = ti.max(emax, ti.abs(eps))
        led.energy_blk[4 * b + 3] = strain
        ti.atomic_max(led.energy[4], emax)
    ti.loop_config(serialize=True)
    for _ in range(1):
        for b in range((n + B - 1) // B):
            led.energy[0] += led.energy_blk[4 * b]
            led.energy[2] += led.energy_blk[4 * b + 1]
            led.energy[5] += led.energy_blk[4 * b + 2]
        for b in range((nr + B - 1) // B):
            led.energy[1] += led.energy_blk[4 * b + 3]
        for b in range(ti.static(P.n_ledger)):
            led.energy[7] += led.diss_damping[b]
            led.energy[8] += led.diss_plastic[b]
            if ti.static(P.has_collisions or P.has_walls):
                led.energy[9] += led.diss_contacts[b]
        led.energy[6] = led.work_loads[None]
