"""Scene → Model → State (STYLE §1).

`build_model(scene)` turns a validated scene into plain NumPy arrays through the one builder
(engine/model/builder.py): ids → indices, half of each rod's mass added to its end particles,
rest lengths defaulted, load tables flattened. The `Model`
holds what does not change while running; `model.state()` gives the integrated `State`
(x, v, plastic strain). Both are plain NumPy: the Taichi engine (`simulation.py`), the NumPy
reference step (`reference.py`) and the direct-stiffness solver (`statics.py`) all start from them.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from engine.model.builder import (Tables, lumped_mass, model_fields, path_distances, row_norm,  # noqa: F401
                                  scene_tables, tables_of)   # lumped_mass: imported from here too
from engine.model.scene import Scene


@dataclass
class Model:
    """What does not change during a run. SI units; N particles, R rods, L loads; every
    per-particle vector (x0, v0, support, load_force, move_force, gravity) has `dim` columns."""
    name: str
    particle_ids: list
    rod_ids: list
    x0: np.ndarray            # (N, dim) initial position [m]
    v0: np.ndarray            # (N, dim) initial velocity [m/s]
    own_mass: np.ndarray      # (N,) particle's own mass [kg]
    mass: np.ndarray          # (N,) lumped mass [kg]: own + half of each attached rod
    radius: np.ndarray        # (N,) collision radius [m], 0 = does not collide
    support: np.ndarray       # (N, dim) bool, restrained components
    rod_nodes: np.ndarray     # (R, 2) int32 end particle indices
    rest_length: np.ndarray   # (R,) L0 [m]
    EA: np.ndarray            # (R,) axial stiffness [N]
    yield_tension: np.ndarray      # (R,) [N], inf = elastic
    yield_compression: np.ndarray  # (R,) [N] (a positive number), inf = elastic
    damping: np.ndarray       # (R,) axial damping coefficient C [N s/m]
    rod_mass: np.ndarray      # (R,) [kg]
    load_node: np.ndarray     # (L,) int32
    load_force: np.ndarray    # (L, dim) full load [N]
    load_ramp: np.ndarray     # (L,) ramp time [s], 0 = not ramped
    load_sched_start: np.ndarray  # (L,) int32 first row in sched_*, -1 = no schedule
    load_sched_len: np.ndarray    # (L,) int32
    sched_t: np.ndarray       # (S,) schedule times [s]
    sched_f: np.ndarray       # (S,) schedule factors [-]
    gravity: np.ndarray       # (dim,) [m/s²] (zeros when absent)
    restitution: float        # particle–particle Cr
    walls: dict | None        # {"box": (x0, y0, x1, y1) | (x0, y0, z0, x1, y1, z1) | None,
                              #  "ground": height along the last axis (y, or z in 3D) | None, "restitution": e}
    body_mass: np.ndarray | None = None   # (N,) the physical mass when `mass` is a relaxation's (static mode)
    # Buckling (docs/numerics.md): yield_compression above already holds min(Fy_c, P_E); this keeps P_E
    # to tell a buckled rod from a yielded one. None or inf: no EI given.
    euler_load: np.ndarray | None = None   # (R,) π²EI/(k·L0)² [N], inf = no buckling
    # Moving loads (docs/scene-format.md), M of them; each travels along its path of particles, P path
    # entries in all (path_node/path_s rows move_path_start[m] .. + move_path_len[m] − 1).
    move_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))   # (M, dim) [N]
    move_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))        # (M,) [m/s]
    move_start: np.ndarray = field(default_factory=lambda: np.zeros(0))        # (M,) start time [s]
    move_ramp: np.ndarray = field(default_factory=lambda: np.zeros(0))         # (M,) [s], 0 = none
    move_sched_start: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # (M,) row in sched_*, -1 none
    move_sched_len: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))    # (M,)
    move_path_start: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))   # (M,) first row in path_*
    move_path_len: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))     # (M,) particles on the path (≥ 2)
    path_node: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # (P,) particle index
    path_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (P,) distance along the path
                                                                     # from its first particle [m] (reference positions)
    dim: int = 2              # 2 (planar) or 3 (spatial), the scene's `dimension`
    # Cables and events (docs/dynamics.md)
    tension_only: np.ndarray | None = None   # (R,) bool: F = EA·max(ε − εp, 0), no compression
    events: tuple = ()        # ((time [s], rod index), ...) in time order: the rod is removed then
    beams: object = None      # frames: engine/model/beams.py `Beams` (bending, rotations), None without

    def __post_init__(self):
        if self.move_force.size == 0 and self.move_force.shape[-1:] != (self.dim,):
            self.move_force = np.zeros((0, self.dim))     # the default (0, 2) in a 3D model

    @property
    def n_particles(self):
        return len(self.x0)

    @property
    def n_rods(self):
        return len(self.rest_length)

    @property
    def n_loads(self):
        return len(self.load_node)

    @property
    def n_moving(self):
        return len(self.move_speed)

    @property
    def buckling_governs(self) -> np.ndarray:
        """(R,) bool: the compression limit is the Euler load (a rod with EI whose P_E ≤ Fy_c)."""
        if self.euler_load is None or len(self.euler_load) != self.n_rods:
            return np.zeros(self.n_rods, bool)
        return np.isfinite(self.euler_load) & (self.euler_load <= self.yield_compression)

    @property
    def cables(self) -> np.ndarray:
        """(R,) bool: the tension-only rods (all False when the model has none)."""
        t = self.tension_only
        return np.zeros(self.n_rods, bool) if t is None or len(t) != self.n_rods else np.asarray(t, bool)

    def removed_by(self, t: float) -> np.ndarray:
        """(R,) bool: the rods the events have removed at time t [s] (an event at T counts from
        the first step that starts at t ≥ T)."""
        out = np.zeros(self.n_rods, bool)
        for time, rod in self.events:
            if time <= t:
                out[rod] = True
        return out

    @property
    def has_yield(self):
        return bool(np.isfinite(self.yield_tension).any() or np.isfinite(self.yield_compression).any()
                    or (self.beams is not None and self.beams.has_plasticity))

    def state(self) -> "State":
        return State(x=self.x0.copy(), v=np.where(self.support, 0.0, self.v0),
                     eps_p=np.zeros(self.n_rods), t=0.0,
                     rot=None if self.beams is None else new_rotation_state(self))

    def load_factor(self, t: float) -> np.ndarray:
        """(L,) load factor at time t: ramp min(t/T, 1), piecewise-linear schedule, else 1."""
        f = np.ones(self.n_loads)
        for k in range(self.n_loads):
            if self.load_ramp[k] > 0:
                f[k] = min(t / self.load_ramp[k], 1.0)
            elif self.load_sched_start[k] >= 0:
                s0, n = self.load_sched_start[k], self.load_sched_len[k]
                f[k] = np.interp(t, self.sched_t[s0:s0 + n], self.sched_f[s0:s0 + n])
        return f

    def moving_factor(self, t: float) -> np.ndarray:
        """(M,) ramp/schedule factor of each moving load at time t (as `load_factor`)."""
        f = np.ones(self.n_moving)
        for m in range(self.n_moving):
            if self.move_ramp[m] > 0:
                f[m] = min(t / self.move_ramp[m], 1.0)
            elif self.move_sched_start[m] >= 0:
                s0, n = self.move_sched_start[m], self.move_sched_len[m]
                f[m] = np.interp(t, self.sched_t[s0:s0 + n], self.sched_f[s0:s0 + n])
        return f

    def moving_position(self, m: int, t: float):
        """Where moving load m is at time t: (a, b, w) — it sits on the segment from particle a
        to particle b, a fraction w ∈ [0, 1] of the way, so a carries (1 − w) and b carries w of
        it (a simply supported stringer). None before its start and after the end of its path."""
        s = self.move_speed[m] * (t - self.move_start[m])
        p0, n = int(self.move_path_start[m]), int(self.move_path_len[m])
        return path_share(self.path_node[p0:p0 + n], self.path_s[p0:p0 + n], s)

    def moving_force(self, t: float) -> np.ndarray:
        """(N, dim) the moving loads' nodal forces at time t [N]."""
        F = np.zeros((self.n_particles, self.dim))
        fac = self.moving_factor(t)
        for m in range(self.n_moving):
            at = self.moving_position(m, t)
            if at is not None:
                a, b, w = at
                P = self.move_force[m] * fac[m]
                F[a] += (1.0 - w) * P
                F[b] += w * P
        return F

    def nodal_loads(self) -> np.ndarray:
        """(N, dim) the nodal loads summed per particle at their full value [N] (ramps and
        schedules at factor 1; no moving load, no gravity): what the linear analyses load."""
        F = np.zeros((self.n_particles, self.dim))
        if self.n_loads:
            np.add.at(F, self.load_node, self.load_force)
        return F

    def external_force(self, t: float, with_gravity=True) -> np.ndarray:
        """(N, dim) nodal loads at time t [N] (fixed and moving; plus gravity m·g)."""
        F = np.zeros((self.n_particles, self.dim))
        if self.n_loads:
            np.add.at(F, self.load_node, self.load_force * self.load_factor(t)[:, None])
        if self.n_moving:
            F += self.moving_force(t)
        if with_gravity:
            F += self.mass[:, None] * self.gravity[None, :]
        return F

    @property
    def settle_time(self) -> float:
        """Time after which every load is constant [s] (for `stop: equilibrium`)."""
        t = 0.0
        for k in range(self.n_loads):
            if self.load_ramp[k] > 0:
                t = max(t, float(self.load_ramp[k]))
            elif self.load_sched_start[k] >= 0:
                s0, n = self.load_sched_start[k], self.load_sched_len[k]
                t = max(t, float(self.sched_t[s0 + n - 1]))
        for m in range(self.n_moving):       # a moving load changes until it leaves its path
            p0, n = self.move_path_start[m], self.move_path_len[m]     # (its factor after that
            end = self.move_start[m] + self.path_s[p0 + n - 1] / self.move_speed[m]   # scales nothing)
            t = max(t, float(end))
        for time, _ in self.events:          # a member loss changes the structure then
            t = max(t, float(time))
        return t

    def load_scale(self, t=None) -> float:
        """Largest |external force| on a particle, gravity included [N] (full loads if t is None)."""
        t = self.settle_time if t is None else t
        F = self.external_force(max(t, self.settle_time) if t is None else t)
        with np.errstate(over="ignore"):    # |F| > 1e154 N: inf, as before, without a warning
            scale = float(np.sqrt((F ** 2).sum(axis=1)).max()) if self.n_particles else 0.0
        if self.n_moving:                    # a moving load has left its path by the settle time
            top = [max(1.0, float(self.sched_f[s0:s0 + n].max())) if s0 >= 0 else 1.0
                   for s0, n in zip(self.move_sched_start, self.move_sched_len)]
            scale = max(scale, float((row_norm(self.move_force) * top).max()))
        return scale

    def with_changes(self, **kw) -> "Model":
        return replace(self, **kw)

    @classmethod
    def from_tables(cls, tables: Tables) -> "Model":
        """The model of particle, rod, load and moving-load tables (engine/model/builder.py: lumped
        masses, compression limits, schedules, paths, cables, beams derived there)."""
        return cls(**model_fields(tables))

    def tables(self) -> Tables:
        """This model's tables: `Model.from_tables(m.tables())` has m's arrays, bit for bit."""
        return tables_of(self)

    def with_moving_load(self, path, force, speed, start=0.0, ramp=0.0) -> "Model":
        """This model plus a load `force` [N] travelling along the particles `path` (indices) at
        `speed` [m/s] from time `start` [s] (distances from the reference positions x0)."""
        path = np.asarray(path, np.int32)
        cat = lambda a, v, dtype=float: np.concatenate([a, np.asarray(v, dtype).reshape(-1)]).astype(dtype)
        return self.with_changes(
            move_force=np.vstack([self.move_force.reshape(-1, self.dim),
                                  np.asarray(force, float).reshape(1, self.dim)]),
            move_speed=cat(self.move_speed, speed), move_start=cat(self.move_start, start),
            move_ramp=cat(self.move_ramp, ramp),
            move_sched_start=cat(self.move_sched_start, -1, np.int32),
            move_sched_len=cat(self.move_sched_len, 0, np.int32),
            move_path_start=cat(self.move_path_start, len(self.path_node), np.int32),
            move_path_len=cat(self.move_path_len, len(path), np.int32),
            path_node=cat(self.path_node, path, np.int32),
            path_s=cat(self.path_s, path_distances(self.x0, path)))

    def moving_paths(self) -> list:
        """The moving loads' paths, each an (n,) array of particle indices."""
        return [self.path_node[p0:p0 + n] for p0, n in zip(self.move_path_start, self.move_path_len)]


@dataclass
class State:
    """What a run integrates: positions, velocities, plastic strains, time."""
    x: np.ndarray      # (N, dim) [m]
    v: np.ndarray      # (N, dim) [m/s]
    eps_p: np.ndarray  # (R,) plastic strain [-]
    t: float           # [s]
    rot: dict | None = None   # frames: theta (N,) [rad], omega (N,) [rad/s], beta_p (R, 2) [rad]

    def copy(self):
        rot = None if self.rot is None else {k: v.copy() for k, v in self.rot.items()}
        return State(self.x.copy(), self.v.copy(), self.eps_p.copy(), self.t, rot)


def new_rotation_state(model):
    """A frame's rotational state at rest: particle rotations θ and angular velocities ω, and the
    beams' plastic end rotations βp (engine/model/beams.py)."""
    n, R = model.n_particles, model.n_rods
    return {"theta": np.zeros(n), "omega": np.zeros(n), "beta_p": np.zeros((R, 2))}


def path_share(nodes, s_nodes, s):
    """A point at distance s along a path of particles `nodes` (cumulative distances `s_nodes`
    [m], increasing): (a, b, w) with w the fraction of the way from a to b, or None when s lies
    before the path's start or beyond its end. A point on an interior particle belongs to the
    segment that ends there (w = 1). The kernels (`forces.moving_load_at`) do the same."""
    n = len(nodes)
    if not (0.0 <= s <= s_nodes[n - 1]):
        return None
    q = 0
    for k in range(1, n - 1):
        if s > s_nodes[k]:
            q = k
    w = (s - s_nodes[q]) / (s_nodes[q + 1] - s_nodes[q])
    return int(nodes[q]), int(nodes[q + 1]), float(w)








def build_model(scene: Scene) -> Model:
    """The scene's model: its tables (engine/model/builder.py `scene_tables`) built by the one
    builder, which the window's edits use too (engine/model/edits.py)."""
    return Model.from_tables(scene_tables(scene))


# -- what a rod's force means for its limits (one rule: every command and picture uses it) ------
YIELD_TOL = 1e-6  # yielded while |F| ≥ (1 − 1e-6)·Fy on that side


def yielded(model, rod_force):
    """(R,) bool: the rod's force sits on a yield limit (not on its Euler load: see `buckled`)."""
    f = np.asarray(rod_force)
    return ((f >= (1 - YIELD_TOL) * model.yield_tension) & np.isfinite(model.yield_tension)) | \
           (_on_compression_limit(model, f) & ~model.buckling_governs)


def buckled(model, rod_force):
    """(R,) bool: the rod sits on its Euler load π²EI/(k·L0)² (a rod with EI whose Euler load is
    its compression limit, docs/numerics.md)."""
    return _on_compression_limit(model, np.asarray(rod_force)) & model.buckling_governs


def _on_compression_limit(model, f):
    return (-f >= (1 - YIELD_TOL) * model.yield_compression) & np.isfinite(model.yield_compression)
