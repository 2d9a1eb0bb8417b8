"""The finite particle method in Taichi: fields for Model and State, and the step.

One step (paper section 2.1), as a short fixed list of named stages:

    taylor2 / euler:  clear → gravity → loads → rods (Hooke + plasticity, damping) → supports
                      → integrate → collisions → walls
    verlet:           kick + drift → collisions → walls → clear → gravity → loads → rods
                      → supports → kick

Only the stages of the effects the scene calls for are compiled (`ti.static`), and `self.passes`
lists them. Two layouts of the same stages:
  * fused    — many steps inside ONE kernel launch, serially (lecture-size scenes are bound by
               launch cost: FACTS.md, ≈ 60× faster than a launch per stage per step);
  * parallel — one launch per step, each stage a parallel loop, rod forces scattered with atomic
               adds (`atomic`) or (`gather`) stored per rod and summed per particle over a fixed
               CSR adjacency, deterministic, with the supports and the kicks in the particle
               pass (and, where nothing runs between them, the next step's drift too).
Rods are held sorted by their first node (better locality for every layout, and the rods a
particle begins are one contiguous run); `rod_order` maps them back to the model's numbering on
the way in and out.
The caller picks the Taichi backend (`ti.init`); nothing here initialises Taichi.
"""

from collections import Counter

import numpy as np
import taichi as ti

from .effects import infer_effects, passes_for
from .integrators import INTEGRATORS
from .kernels import contacts, forces
from .model import State

FUSED_MAX = 200_000     # particles + rods up to which the fused (serial, many-steps) layout runs
                        # (fpm bench: at 3e4 rods serial-fused ≈ 117 M rod-updates/s, parallel ≈ 20–40 M)
GATHER_MIN_RODS = 50_000  # rods from which the deterministic gather beats atomics (FACTS.md)
LEDGER_BLOCK = 2048     # parallel layouts: rods (or particles) per ledger block (fixed: reproducible)
MEASURE_BLOCK = 4096    # elements per partial sum of `measure` (fixed: reproducible)


def reference_origin(x0):
    """The origin of the engine's coordinates: the centre of the model's bounding box, rounded to
    a multiple of the power of two at least its size, so that x0 − origin is exact and a model's
    engine coordinates are at most about its size wherever it sits (at absolute positions of
    1e4 m one ulp is 1.8e-12 m: the steps' updates round away and the equilibrium residual
    freezes). A model whose centre lies within half that power of two of 0 (every shipped scene)
    keeps the origin 0: bit for bit as before."""
    x0 = np.asarray(x0, float)
    if len(x0) == 0:
        return np.zeros(2)
    lo, hi = x0.min(axis=0), x0.max(axis=0)
    size = float((hi - lo).max())
    if not size > 0:
        size = float(np.abs(x0).max()) or 1.0
    grid = 2.0 ** np.ceil(np.log2(size))
    return np.round(0.5 * (lo + hi) / grid) * grid + 0.0      # + 0.0: no −0


def _pad(a, n, fill=0):
    a = np.asarray(a)
    out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
    out[: len(a)] = a
    return out


@ti.data_oriented
class Simulation:
    """A model uploaded to Taichi fields, with its state, advanced by `advance(n)`.

    Field names follow the scene file; units are SI. N = particle capacity, R = rod capacity.
    """

    def __init__(self, model, effects=None, integrator="verlet", precision="f64",
                 dt=1e-4, stop_equilibrium=False, layout="auto", capacity=None, static=False):
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator '{integrator}'")
        self.model = model
        self.effects = effects if isinstance(effects, frozenset) else infer_effects(model, effects)
        self.integrator_name = integrator
        self.integ = INTEGRATORS[integrator]
        self.precision = precision
        self.real = ti.f64 if precision == "f64" else ti.f32
        self.np_real = np.float64 if precision == "f64" else np.float32
        self.dt = float(dt)
        self.t = 0.0
        size = model.n_particles + model.n_rods
        # on a GPU a serial loop runs on one thread: auto takes the parallel layouts there, the
        # deterministic gather wherever there are rods
        gpu = ti.lang.impl.current_cfg().arch not in (ti.x64, ti.arm64)
        # disc scenes stay serial at any size: their Gauss–Seidel sweeps are serial anyway
        # (fpm bench, 3e5 discs: fused 15.0, parallel 10.8 M particle-steps/s)
        discs = "collisions" in self.effects and model.n_rods < GATHER_MIN_RODS
        if gpu and layout == "fused":
            raise ValueError("layout 'fused' runs serial loops, which Taichi's Vulkan backend does not run "
                             "correctly (measured); use 'auto', 'gather' or 'atomic' on a GPU backend")
        self.fused = layout == "fused" or (layout == "auto" and not gpu and (size <= FUSED_MAX or discs))
        # auto never takes `atomic`: its float atomic adds sum in whatever order the threads
        # come, so its results are not reproducible bit for bit (SPEC §1); gather is, at any size
        self.gather = layout == "gather" or (layout == "auto" and not self.fused)
        self.layout = "fused" if self.fused else ("gather" if self.gather else "atomic")
        # compile-time switches: a pass not called for is never compiled
        eff = self.effects
        self.has_gravity = "gravity" in eff
        self.has_loads = "loads" in eff
        self.has_rods = "rods" in eff
        self.has_plasticity = "plasticity" in eff
        self.has_damping = "damping" in eff
        self.has_collisions = "collisions" in eff
        self.has_walls = "walls" in eff and model.walls is not None
        self.has_box = self.has_walls and model.walls.get("box") is not None
        self.has_ground = self.has_walls and model.walls.get("ground") is not None
        self.track_residual = bool(stop_equilibrium) or static
        self.static = bool(static)      # dynamic relaxation: kinetic damping + a global load factor
        # gather, two passes (rods store, particles gather); the residual needs the damping
        # forces apart, so a run that tracks it uses the one-pass gather (each rod from both ends)
        self.gather2 = self.gather and not self.track_residual
        # fewer loops per step: velocity Verlet's closing kick runs in the supports (or gather)
        # loop; the scatter layouts start the force buffers in the drift loop; and the gather
        # particle pass may take the next step's drift when nothing runs in between
        self.kick_in_forces = integrator == "verlet"
        # taylor2 / euler: the update of each particle runs in the supports (or gather) loop
        self.has_forces = self.has_gravity or self.has_loads or self.has_rods
        self.integrate_in_forces = integrator != "verlet" and self.has_forces
        # no gravity, loads or rods (a disc scene): no force stage at all, a stays 0
        self.init_in_drift = integrator == "verlet" and not self.gather and self.has_forces
        self.merge_drift = self.gather2 and self.kick_in_forces and not (self.has_collisions or self.has_walls)
        self.passes = passes_for(eff, integrator, ("gather2" if self.gather2 else "gather1")
                                 if self.gather else self.layout)
        self.launches = Counter()   # kernel name → launches from Python
        self.steps_taken = 0
        cap = capacity or {}
        self.cap_n = max(1, cap.get("particles", model.n_particles))
        self.cap_r = max(1, cap.get("rods", model.n_rods))
        self.cap_l = max(1, cap.get("loads", model.n_loads))
        self.cap_s = max(1, cap.get("schedule", len(model.sched_t)))
        self.cap_m = max(1, cap.get("moving", model.n_moving))
        self.cap_p = max(2, cap.get("path", len(model.path_node)))
        self.origin = np.zeros(2)    # x, x0 and the walls are held relative to it (upload_model)
        # the damping and plastic ledgers are summed per fixed block of the loop that owns the
        # rods (one block in the serial fused layout), never by a float atomic add
        biggest = max(self.cap_n, self.cap_r)
        self.ledger_block = biggest + 1 if self.fused else LEDGER_BLOCK
        self.n_ledger = -(-biggest // self.ledger_block)
        self.n_measure = -(-biggest // MEASURE_BLOCK)
        self._allocate()
        self.upload_model(model)
        self.set_state(model.state())

    # ---------------------------------------------------------------------------------------
    def _allocate(self):
        """Every field of the simulation, placed in its own SNode tree (see `_place`)."""
        real, N, R = self.real, self.cap_n, self.cap_r
        pending = []

        def S(dtype, n, k=0):
            f = ti.Vector.field(k, dtype) if k else ti.field(dtype)
            pending.append((n, f, dtype in (ti.f64, ti.i64)))
            return f

        V = lambda n, k=2, dtype=real: S(dtype, n, k)
        self.n_particles, self.n_rods, self.n_loads = S(ti.i32, ()), S(ti.i32, ()), S(ti.i32, ())
        # -- model: does not change while running
        self.mass = S(real, N)            # lumped mass [kg]
        self.inv_mass = S(real, N)        # 1/m [1/kg] (0 for massless, fully supported nodes)
        self.fixed = V(N, 2, ti.i32)  # restrained components
        self.x0 = V(N)                    # initial position [m]
        self.rod_i, self.rod_j = S(ti.i32, R), S(ti.i32, R)
        self.rod_L0 = S(real, R)          # rest length [m]
        self.rod_inv_L0 = S(real, R)      # 1/L0 [1/m] (no division in the step)
        self.rod_eps_t = S(real, R)       # elastic strain range in tension Fy_t/EA [-]
        self.rod_eps_c = S(real, R)       # elastic strain range in compression Fy_c/EA [-]
        self.rod_EA = S(real, R)          # axial stiffness [N]
        self.rod_C = S(real, R)           # damping coefficient [N s/m]
        # adjacency (rods sorted by first node): particle i begins rods rod_begin[i] .. [i + 1] − 1
        # and ends rods adj_end[end_start[i] .. end_start[i + 1] − 1]
        self.rod_begin, self.end_start = S(ti.i32, N + 1), S(ti.i32, N + 1)
        self.adj_end = S(ti.i32, R)
        if self.gather2:
            self.rod_fvec = V(R)          # a rod's force on its first node [N] (gather pass 1)
            if self.has_loads:
                self.fext = V(N)          # nodal loads per particle [N]
        L = self.cap_l
        self.load_node, self.load_force = S(ti.i32, L), V(L)
        self.load_ramp = S(ti.f64, L)     # [s], 0: not ramped
        self.load_sched_start, self.load_sched_len = S(ti.i32, L), S(ti.i32, L)
        self.sched_t, self.sched_f = S(ti.f64, self.cap_s), S(ti.f64, self.cap_s)
        # moving loads (SPEC §2): each along its rows of path_node/path_s
        M, P = self.cap_m, self.cap_p
        self.n_moving, self.n_path = S(ti.i32, ()), S(ti.i32, ())
        self.move_force = V(M)            # [N]
        self.move_speed, self.move_start = S(ti.f64, M), S(ti.f64, M)   # [m/s], [s]
        self.move_ramp = S(ti.f64, M)     # [s], 0: not ramped
        self.move_sched_start, self.move_sched_len = S(ti.i32, M), S(ti.i32, M)
        self.move_path_start, self.move_path_len = S(ti.i32, M), S(ti.i32, M)
        self.path_node = S(ti.i32, P)     # particle index
        self.path_s = S(ti.f64, P)        # distance along the path from its first particle [m]
        self.gravity = V(())  # [m/s²]
        if self.static and self.has_gravity:
            self.weight = V(N)            # m·g from the physical mass [N] (the relaxation's mass is fictitious)
        # -- state: integrated
        self.x, self.v, self.a = V(N), V(N), V(N)  # [m], [m/s], [m/s²]
        self.eps_p = S(real, R)           # plastic strain [-]
        # -- derived from the state
        self.f, self.fd = V(N), V(N)      # external + elastic–plastic / damping forces [N]
        self.reaction = V(N)              # support reactions [N]
        self.rod_force = S(real, R)       # elastic–plastic axial force EA(ε − εp) [N]
        # -- ledgers (f64 whatever the precision)
        self.work_loads = S(ti.f64, ())   # external work of the nodal loads [J]
        self.diss_damping = S(ti.f64, self.n_ledger)  # energy dissipated by rod damping, per block [J]
        self.diss_plastic = S(ti.f64, self.n_ledger)  # energy dissipated by plastic flow, per block [J]
        self.residual = S(ti.f64, ())     # max |f| on free components at the last force evaluation [N]
        self.eq_count = S(ti.i32, ())     # consecutive steps below the equilibrium threshold
        self.eq_threshold = S(ti.f64, ())
        self.settle_time = S(ti.f64, ())
        self.stop_flag = S(ti.i32, ())
        self.steps_done = S(ti.i32, ())
        self.energy = S(ti.f64, 10)       # `measure`'s totals
        self.energy_blk = S(ti.f64, self.n_measure * 4)   # its partial sums per block
        if self.static:
            self.load_level = S(ti.f64, ())   # factor on every external force (load increments)
            self.ke, self.ke_prev = S(ti.f64, ()), S(ti.f64, ())
            self.ke_resets = S(ti.i32, ())
        if self.has_collisions:
            self.radius = S(real, N)
            self.coll_w = S(real, N)      # inverse mass for contacts (0: immovable)
            self.coll_idx = S(ti.i32, N)
            self.n_coll = S(ti.i32, ())
            self.x_prev = V(N)
            self.cell_capacity = 4 * N + 16
            self.pair_capacity = 8 * N + 16
            self.contact_sweeps = 4
            # as a field: a serial loop with a compile-time bound runs only its first few
            # iterations on Taichi's Vulkan backend (measured on lavapipe; run-time bounds work)
            self.max_sweeps = S(ti.i32, ())
            self.revisit_all = False      # True: every pair in every sweep (tests: the skip is exact)
            self.contact_margin = 0.25    # near pairs within 1.25·(r_i + r_j) are candidates
            self.cell_count = S(ti.i32, self.cell_capacity)
            self.cell_start = S(ti.i32, self.cell_capacity + 1)
            self.coll_cell = S(ti.i32, N)    # cell of colliding particle k
            self.cs_id, self.cs_cell = S(ti.i32, N), S(ti.i32, N)   # slots in cell order:
            self.cs_r, self.cs_x = S(real, N), V(N)                  # particle, cell, radius, position
            self.touched = S(ti.i32, N)      # the sweep that last moved a particle
            if not self.fused:
                self.pair_start = S(ti.i32, N)   # parallel layouts: each slot's first pair
            self.sweeps_done = S(ti.i32, ())   # Gauss–Seidel sweeps run (all steps): the stamp clock
            self.pair_i, self.pair_j = S(ti.i32, self.pair_capacity), S(ti.i32, self.pair_capacity)
            self.n_pairs, self.pair_overflow = S(ti.i32, ()), S(ti.i32, ())
            self.grid_bb = S(real, 4)
            self.grid_origin = V(())
            self.grid_h, self.grid_h_min = S(real, ()), S(real, ())
            self.grid_nx, self.grid_ny = S(ti.i32, ()), S(ti.i32, ())
            self.restitution = S(real, ())
        elif self.has_walls:
            self.radius = S(real, N)
        if self.has_walls:
            self.wall_e, self.wall_ground = S(real, ()), S(real, ())
            self.wall_box = V((), 4)
        self._place(pending)

    def _place(self, pending):
        """Place the fields in two SNode trees of their own, one for the 8-byte types and one for
        the 4-byte ones: Taichi's Vulkan backend packs a tree's fields without alignment padding,
        and an f64 field at an offset of 4 mod 8 silently aliases the last element of the field
        before it (taichi-dev/taichi #8803; seen here as wrong forces on `--arch vulkan`)."""
        self._snode_trees = []
        for wide in (True, False):
            fb = ti.FieldsBuilder()
            for n, f, is_wide in pending:
                if is_wide == wide:
                    (fb.place(f) if n == () else fb.dense(ti.i, n).place(f))
            if any(w == wide for _, _, w in pending):
                self._snode_trees.append(fb.finalize())

    # ---------------------------------------------------------------------------------------
    def upload_model(self, model):
        """(Re)load the constant data; used at start and by live edits (no recompilation)."""
        if model.n_particles > self.cap_n or model.n_rods > self.cap_r or model.n_loads > self.cap_l \
                or len(model.sched_t) > self.cap_s or model.n_moving > self.cap_m \
                or len(model.path_node) > self.cap_p:
            raise ValueError("model exceeds the simulation's capacity")
        self.model = model
        r, N, R, L = self.np_real, self.cap_n, self.cap_r, self.cap_l
        self._rebase(reference_origin(model.x0))
        self.n_particles[None] = model.n_particles
        self.n_rods[None] = model.n_rods if self.has_rods else 0
        self.n_loads[None] = model.n_loads if self.has_loads else 0
        self.mass.from_numpy(_pad(model.mass.astype(r), N))
        with np.errstate(divide="ignore"):
            inv = np.where(model.mass > 0, 1.0 / np.where(model.mass > 0, model.mass, 1), 0.0)
        self.inv_mass.from_numpy(_pad(inv.astype(r), N))
        self.fixed.from_numpy(_pad(model.support.astype(np.int32), N))
        self.reaction.fill(0)
        self.x0.from_numpy(_pad(self._to_engine(model.x0).astype(r), N))
        nodes = model.rod_nodes
        o = self.rod_order = np.lexsort((nodes[:, 1], nodes[:, 0])) if model.n_rods else np.zeros(0, int)
        self.rod_i.from_numpy(_pad(nodes[o, 0].astype(np.int32), R))
        self.rod_j.from_numpy(_pad(nodes[o, 1].astype(np.int32), R))
        self.rod_L0.from_numpy(_pad(model.rest_length[o].astype(r), R, 1))
        self.rod_inv_L0.from_numpy(_pad((1.0 / model.rest_length[o]).astype(r), R, 1))
        self.rod_eps_t.from_numpy(_pad((model.yield_tension / model.EA)[o].astype(r), R, np.inf))
        self.rod_eps_c.from_numpy(_pad((model.yield_compression / model.EA)[o].astype(r), R, np.inf))
        self.rod_EA.from_numpy(_pad(model.EA[o].astype(r), R, 1))
        self.rod_C.from_numpy(_pad(model.damping[o].astype(r), R))
        first, second = nodes[o, 0], nodes[o, 1]
        csr = lambda ends: np.concatenate([[0], np.cumsum(np.bincount(ends, minlength=N))]).astype(np.int32)
        self.rod_begin.from_numpy(csr(first))
        self.end_start.from_numpy(csr(second))
        self.adj_end.from_numpy(_pad(np.argsort(second, kind="stable").astype(np.int32), R))
        self.load_node.from_numpy(_pad(model.load_node, L))
        self.load_force.from_numpy(_pad(model.load_force.astype(r), L))
        self.load_ramp.from_numpy(_pad(model.load_ramp, L))
        self.load_sched_start.from_numpy(_pad(np.maximum(model.load_sched_start, 0), L))
        self.load_sched_len.from_numpy(_pad(model.load_sched_len, L))
        self.sched_t.from_numpy(_pad(model.sched_t, self.cap_s))
        self.sched_f.from_numpy(_pad(model.sched_f, self.cap_s))
        self.upload_moving_loads(model)
        self.gravity[None] = model.gravity.astype(r) if self.has_gravity else np.zeros(2, r)
        if self.static and self.has_gravity:
            body = model.extra.get("body_mass", model.mass)     # relaxation.relaxation_model
            self.weight.from_numpy(_pad((body[:, None] * model.gravity[None, :]).astype(r), N))
        self.settle_time[None] = model.settle_time
        if self.has_collisions or self.has_walls:
            self.radius.from_numpy(_pad(model.radius.astype(r), N))
        if self.has_collisions:
            coll = np.flatnonzero(model.radius > 0).astype(np.int32)
            self.coll_idx.from_numpy(_pad(coll, N))
            self.n_coll[None] = len(coll)
            w = np.where(model.support.any(axis=1), 0.0, inv)
            self.coll_w.from_numpy(_pad(w.astype(r), N))
            # cells at least as large as the widest candidate distance: 2·r_max·(1 + margin)
            self.grid_h_min[None] = 2.0 * float(model.radius.max()) * (1 + self.contact_margin) if len(coll) else 1.0
            self.grid_bb.from_numpy(np.array([1e30, 1e30, -1e30, -1e30], r))
            self.restitution[None] = model.restitution
            self.max_sweeps[None] = self.contact_sweeps
        if self.has_walls:
            w = model.walls
            self.wall_e[None] = w["restitution"]
            ox, oy = self.origin
            self.wall_ground[None] = w["ground"] - oy if w.get("ground") is not None else -1e30
            self.wall_box[None] = (np.subtract(w["box"], (ox, oy, ox, oy)) if w.get("box") is not None
                                   else (-1e30, -1e30, 1e30, 1e30))
        self._primed = False
        self._rod_force_fresh = False

    def upload_moving_loads(self, model):
        """The moving loads' tables (SPEC §2); the loads stage loops over them after the fixed
        loads (a run-time count: a live session adds one without recompiling)."""
        M, P = self.cap_m, self.cap_p
        self.n_moving[None] = model.n_moving if self.has_loads else 0
        self.n_path[None] = len(model.path_node) if self.has_loads else 0
        self.move_force.from_numpy(_pad(model.move_force.astype(self.np_real), M))
        self.move_speed.from_numpy(_pad(model.move_speed, M, 1.0))
        self.move_start.from_numpy(_pad(model.move_start, M))
        self.move_ramp.from_numpy(_pad(model.move_ramp, M))
        self.move_sched_start.from_numpy(_pad(np.maximum(model.move_sched_start, 0).astype(np.int32), M))
        self.move_sched_len.from_numpy(_pad(model.move_sched_len.astype(np.int32), M))
        self.move_path_start.from_numpy(_pad(model.move_path_start.astype(np.int32), M))
        self.move_path_len.from_numpy(_pad(model.move_path_len.astype(np.int32), M))
        self.path_node.from_numpy(_pad(model.path_node.astype(np.int32), P))
        self.path_s.from_numpy(_pad(model.path_s, P))

    def _rebase(self, origin):
        """Move the engine's frame to a new origin, carrying the positions held (live edits)."""
        if np.array_equal(origin, self.origin):
            return
        shift = (self.origin - origin).astype(self.np_real)
        for fld in (self.x, getattr(self, "x_prev", None)):
            if fld is not None:
                fld.from_numpy(fld.to_numpy() + shift)
        self.origin = origin

    def _to_engine(self, x):
        return x - self.origin if self.origin.any() else x

    def set_state(self, state):
        r, N, R = self.np_real, self.cap_n, self.cap_r
        xe = self._to_engine(state.x)
        self.x.from_numpy(_pad(xe.astype(r), N))
        self.v.from_numpy(_pad(state.v.astype(r), N))
        self.eps_p.from_numpy(_pad(state.eps_p[self.rod_order].astype(r), R))
        if self.has_collisions:
            self.x_prev.from_numpy(_pad(xe.astype(r), N))
        self.t = float(state.t)
        self.a.fill(0)
        self._primed = False
        self._rod_force_fresh = False
        self.eq_count[None] = 0
        self.stop_flag[None] = 0

    def get_state(self):
        n, nr = self.model.n_particles, self.model.n_rods
        x = self.x.to_numpy()[:n].astype(float)
        if self.origin.any():
            x += self.origin
        return State(x=x, v=self.v.to_numpy()[:n].astype(float),
                     eps_p=self._model_order(self.eps_p.to_numpy()[:nr]), t=self.t)

    def plastic_strain(self):
        """Plastic strain per rod in the model's order [-], (n_rods,): one copy of one field."""
        return self._model_order(self.eps_p.to_numpy()[:self.model.n_rods])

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
        self.work_loads[None] = 0.0
        self.diss_damping.fill(0)
        self.diss_plastic.fill(0)

    def snapshot(self):
        """The integrated state and ledgers, raw (engine order), for `restore`: what a divergence
        check keeps to bring back the last finite state."""
        return {"x": self.x.to_numpy(), "v": self.v.to_numpy(), "eps_p": self.eps_p.to_numpy(),
                "t": (self._t_base, self._k), "work_loads": float(self.work_loads[None]),
                "diss_damping": self.diss_damping.to_numpy(), "diss_plastic": self.diss_plastic.to_numpy()}

    def restore(self, snap):
        self.x.from_numpy(snap["x"])
        self.v.from_numpy(snap["v"])
        self.eps_p.from_numpy(snap["eps_p"])
        if self.has_collisions:
            self.x_prev.from_numpy(snap["x"])
        self._t_base, self._k = snap["t"]
        self.work_loads[None] = snap["work_loads"]
        self.diss_damping.from_numpy(snap["diss_damping"])
        self.diss_plastic.from_numpy(snap["diss_plastic"])
        self.a.fill(0)
        self._primed = False
        self._rod_force_fresh = False
        self.eq_count[None] = 0
        self.stop_flag[None] = 0

    # -- the step -----------------------------------------------------------------------------
    @ti.func
    def _forces(self, t, dt, write: ti.template(), drift_next, initialized: ti.template(),
                in_step: ti.template()):
        """Forces at time t → accelerations (and, in a step, velocity Verlet's closing kick or the
        taylor2 / euler update). `initialized`: the drift pass already set f = m·g (scatter
        layouts, `init_in_drift`)."""
        kick = ti.static(write and self.kick_in_forces)
        integrate = ti.static(in_step and self.integrate_in_forces)
        if ti.static(self.gather2 and write):
            if ti.static(self.has_loads):
                forces.eval_loads_ext(self, t, dt)
            if ti.static(self.has_rods):
                forces.eval_rods_store(self, dt)
            forces.gather_particles(self, ti.cast(dt, self.real), kick, drift_next, integrate)
        else:
            if ti.static(self.gather):
                forces.eval_particle_forces_gather(self, dt, write)   # assigns: gravity + rods
                if ti.static(self.has_loads):
                    forces.eval_loads(self, t, dt)
            else:
                if ti.static(not initialized):
                    forces.init_forces(self, write)
                if ti.static(self.has_loads):
                    forces.eval_loads(self, t, dt)
                if ti.static(self.has_rods):
                    forces.eval_rod_forces(self, dt, write)
            if ti.static(self.track_residual):
                self.residual[None] = 0.0
            forces.apply_supports(self, ti.cast(dt, self.real), write, kick, integrate)

    @ti.func
    def start_particle(self, i):
        """Called by the drift pass per particle (integrators): the scatter layouts start the
        force evaluation there (f = m·g), saving a loop."""
        if ti.static(self.init_in_drift):
            forces.init_particle_forces(self, i, True)

    @ti.func
    def _contacts(self):
        if ti.static(self.has_collisions):
            contacts.solve_collisions(self)
        if ti.static(self.has_walls):
            contacts.solve_walls(self)

    @ti.func
    def _kinetic_damping(self):
        """Dynamic relaxation: at each peak of the kinetic energy, stop every particle."""
        if ti.static(self.static):
            self.ke[None] = 0.0
            for i in range(self.n_particles[None]):
                self.ke[None] += ti.cast(self.mass[i] * self.v[i].dot(self.v[i]), ti.f64)
            for _ in range(1):
                if self.ke[None] < self.ke_prev[None]:
                    self.ke_prev[None] = 0.0
                    self.ke[None] = -1.0
                    self.ke_resets[None] += 1
                else:
                    self.ke_prev[None] = self.ke[None]
            for i in range(self.n_particles[None]):
                if self.ke[None] < 0:
                    self.v[i] = ti.Vector([0.0, 0.0], self.real)

    @ti.func
    def _check_equilibrium(self, t_force):
        if ti.static(self.track_residual):
            if t_force >= self.settle_time[None] and self.residual[None] < self.eq_threshold[None]:
                self.eq_count[None] += 1
            else:
                self.eq_count[None] = 0
            if self.eq_count[None] >= 20:
                self.stop_flag[None] = 1

    @ti.func
    def _step(self, t, dt_, drift_done: ti.template(), drift_next):
        """One step. `drift_done`: the previous step's particle pass already took this step's
        opening kick and drift; `drift_next` ≠ 0: this one takes the next step's (gather layout,
        `merge_drift`); both are off elsewhere."""
        dt = ti.cast(dt_, self.real)
        if ti.static(not drift_done):    # compile time: a loop under a run-time `if` runs serially
            self.integ.pre(self, dt)
        if ti.static(self.integ.forces_after_drift):
            self._contacts()
            if ti.static(self.has_forces):
                self._forces(t + dt_, dt_, True, drift_next, ti.static(self.init_in_drift), True)
            if ti.static(not self.kick_in_forces):
                self.integ.post(self, dt)
            self._kinetic_damping()
            self._check_equilibrium(t + dt_)
        else:
            if ti.static(self.has_forces):
                self._forces(t, dt_, True, 0, False, True)
            if ti.static(not self.integrate_in_forces):
                self.integ.post(self, dt)
            self._contacts()
            self._kinetic_damping()
            self._check_equilibrium(t)

    @ti.kernel
    def _advance_fused(self, nsub: ti.i32, t_base: ti.f64, k0: ti.f64, dt: ti.f64):
        """nsub steps; step s starts at t_base + (k0 + s)·dt (its index, not a running sum)."""
        self.steps_done[None] = 0
        ti.loop_config(serialize=True)
        for s in range(nsub):
            if self.stop_flag[None] == 0:
                self._step(t_base + (k0 + ti.cast(s, ti.f64)) * dt, dt, False, 0)
                self.steps_done[None] += 1

    @ti.kernel
    def _advance_one(self, t: ti.f64, dt: ti.f64, drift_done: ti.template(), drift_next: ti.i32):
        self._step(t, dt, drift_done, drift_next)

    @ti.func
    def _forces_once(self, t, write: ti.template()):
        """A force evaluation outside the step, serial in the fused layout (as its step)."""
        if ti.static(self.fused):
            ti.loop_config(serialize=True)
            for _ in range(1):
                self._forces(t, 0.0, write, 0, False, False)
        else:
            self._forces(t, 0.0, write, 0, False, False)

    @ti.kernel
    def _eval_forces(self, t: ti.f64):
        """Forces, reactions and rod forces at the current state; writes no state."""
        self._forces_once(t, False)

    @ti.kernel
    def _prime(self, t: ti.f64):
        """Accelerations at the current state (velocity Verlet needs a_n before its first kick)."""
        self._forces_once(t, True)

    @ti.kernel
    def _rod_forces_now(self):
        """rod_force = EA(ε − εp) at the current state (the steps do not store it)."""
        for r in range(self.n_rods[None]):
            forces.rod_axial(self, r, 0.0, False, True)

    @ti.kernel
    def _measure(self):
        """energy[0] kinetic, [1] strain, [2] gravity potential relative to x0 [J], [3] max |x − x0| [m],
        [4] max |ε| over the rods [-], [5] Σ|x − x0|² [m²] (a finiteness witness), [6] work of
        the loads, [7] damping and [8] plastic dissipation [J]. Sums by fixed blocks, the blocks
        then summed in order: the same bits whatever the thread count or timing."""
        for k in ti.static(range(10)):
            self.energy[k] = 0.0
        B = ti.static(MEASURE_BLOCK)
        n, nr = self.n_particles[None], self.n_rods[None]
        for b in range((n + B - 1) // B):
            kin, pot, d2, dmax = ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64)
            for i in range(b * B, ti.min(b * B + B, n)):
                v = ti.cast(self.v[i], ti.f64)
                du = ti.cast(self.x[i] - self.x0[i], ti.f64)
                m = ti.cast(self.mass[i], ti.f64)
                kin += 0.5 * m * v.dot(v)
                if ti.static(self.static and self.has_gravity):
                    pot -= ti.cast(self.weight[i], ti.f64).dot(du)    # the physical weight
                else:
                    pot -= m * ti.cast(self.gravity[None], ti.f64).dot(du)
                d2 += du.dot(du)
                dmax = ti.max(dmax, du.dot(du))
            self.energy_blk[4 * b] = kin
            self.energy_blk[4 * b + 1] = pot
            self.energy_blk[4 * b + 2] = d2
            ti.atomic_max(self.energy[3], ti.sqrt(dmax))
        for b in range((nr + B - 1) // B):
            strain, emax = ti.cast(0.0, ti.f64), ti.cast(0.0, ti.f64)
            for r in range(b * B, ti.min(b * B + B, nr)):
                d = ti.cast(self.x[self.rod_j[r]] - self.x[self.rod_i[r]], ti.f64)
                L0 = ti.cast(self.rod_L0[r], ti.f64)
                eps = (ti.sqrt(d.dot(d)) - L0) / L0
                el = eps - ti.cast(self.eps_p[r], ti.f64)
                strain += 0.5 * ti.cast(self.rod_EA[r], ti.f64) * L0 * el * el
                emax = ti.max(emax, ti.abs(eps))
            self.energy_blk[4 * b + 3] = strain
            ti.atomic_max(self.energy[4], emax)
        ti.loop_config(serialize=True)
        for _ in range(1):
            for b in range((n + B - 1) // B):
                self.energy[0] += self.energy_blk[4 * b]
                self.energy[2] += self.energy_blk[4 * b + 1]
                self.energy[5] += self.energy_blk[4 * b + 2]
            for b in range((nr + B - 1) // B):
                self.energy[1] += self.energy_blk[4 * b + 3]
            for b in range(ti.static(self.n_ledger)):
                self.energy[7] += self.diss_damping[b]
                self.energy[8] += self.diss_plastic[b]
            self.energy[6] = self.work_loads[None]

    @ti.kernel
    def _broad_phase(self):
        contacts.build_grid(self)
        contacts.find_pairs(self)

    def contact_pairs(self):
        """(P, 2) sorted index pairs (i < j) the grid broad phase finds at the current positions."""
        self._broad_phase()
        n = min(int(self.n_pairs[None]), self.pair_capacity)
        i, j = self.pair_i.to_numpy()[:n], self.pair_j.to_numpy()[:n]
        pairs = np.sort(np.stack([i, j], axis=1), axis=1)
        return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]

    # -- driver -------------------------------------------------------------------------------
    def set_equilibrium_threshold(self, value):
        self.eq_threshold[None] = float(value)

    def prime(self, again=False):
        """One force evaluation that writes the accelerations (and the plastic strains)."""
        if again or not self._primed:
            self._prime(self.t)
            self.launches["prime"] += 1
            self._primed = True
            self._rod_force_fresh = False

    def advance(self, n: int) -> int:
        """Take up to n steps; returns how many were taken (fewer when equilibrium was reached)."""
        if n <= 0:
            return 0
        self.prime()
        if self.fused:
            self._advance_fused(n, self._t_base, float(self._k), self._dt)
            self.launches["advance_fused"] += 1
            done = int(self.steps_done[None])
        else:
            done = 0
            m = int(self.merge_drift)
            for k in range(n):
                self._advance_one(self._t_base + (self._k + done) * self._dt, self._dt,
                                  bool(m and k > 0), m * (k < n - 1))
                done += 1
                if self.track_residual and self.stop_flag[None]:
                    break
            self.launches["advance_one"] += done
        self._k += done
        self.steps_taken += done
        self._rod_force_fresh = False
        return done

    def memory_bytes(self) -> int:
        """Bytes held in this simulation's Taichi fields (for `fpm bench`)."""
        total = 0
        for v in vars(self).values():
            if isinstance(v, (ti.Field, ti.MatrixField)):
                n = int(np.prod(v.shape)) if v.shape else 1
                comps = v.n * v.m if isinstance(v, ti.MatrixField) else 1
                total += n * comps * (8 if v.dtype in (ti.f64, ti.i64) else 4)
        return total

    @property
    def reached_equilibrium(self) -> bool:
        return bool(self.stop_flag[None])

    def refresh(self):
        """Update forces, reactions and rod forces for the current state (for results/drawing)."""
        self._eval_forces(self.t)
        self.launches["eval_forces"] += 1
        self._rod_force_fresh = True

    def measure(self) -> dict:
        """The energy ledger and the divergence witnesses: one kernel, one small copy."""
        self._measure()
        self.launches["measure"] += 1
        e = self.energy.to_numpy()
        return {"kinetic": float(e[0]), "strain": float(e[1]), "gravity_potential": float(e[2]),
                "max_displacement": float(e[3]), "max_strain": float(e[4]),
                "sum_displacement2": float(e[5]), "work_loads": float(e[6]),
                "dissipated_damping": float(e[7]), "dissipated_plastic": float(e[8])}

    def derived(self) -> dict:
        """Reactions [N] (N, 2) from the last force evaluation and rod forces [N] (R,) at the
        current state (the same as the last evaluation's, computed on demand)."""
        n, nr = self.model.n_particles, self.model.n_rods
        if self.has_rods and not self._rod_force_fresh:
            self._rod_forces_now()        # EA(ε − εp) at the current state: what the last step used
            self.launches["rod_forces_now"] += 1
            self._rod_force_fresh = True
        rf = self._model_order(self.rod_force.to_numpy()[:nr]) if self.has_rods else np.zeros(nr)
        return {"reaction": self.reaction.to_numpy()[:n].astype(float), "rod_force": rf}
