"""Scene → Model → State (STYLE §1).

`build_model(scene)` turns a validated scene into plain NumPy arrays: ids → indices, half of each
rod's mass added to its end particles, rest lengths defaulted, load tables flattened. The `Model`
holds what does not change while running; `model.state()` gives the integrated `State`
(x, v, plastic strain). Both are plain NumPy: the Taichi engine (`simulation.py`), the NumPy
reference step (`reference.py`) and the direct-stiffness solver (`statics.py`) all start from them.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .scene import Scene


@dataclass
class Model:
    """What does not change during a run. SI units; N particles, R rods, L loads."""
    name: str
    particle_ids: list
    rod_ids: list
    x0: np.ndarray            # (N, 2) initial position [m]
    v0: np.ndarray            # (N, 2) initial velocity [m/s]
    own_mass: np.ndarray      # (N,) particle's own mass [kg]
    mass: np.ndarray          # (N,) lumped mass [kg]: own + half of each attached rod
    radius: np.ndarray        # (N,) collision radius [m], 0 = does not collide
    support: np.ndarray       # (N, 2) bool, restrained components
    rod_nodes: np.ndarray     # (R, 2) int32 end particle indices
    rest_length: np.ndarray   # (R,) L0 [m]
    EA: np.ndarray            # (R,) axial stiffness [N]
    yield_tension: np.ndarray      # (R,) [N], inf = elastic
    yield_compression: np.ndarray  # (R,) [N] (a positive number), inf = elastic
    damping: np.ndarray       # (R,) axial damping coefficient C [N s/m]
    rod_mass: np.ndarray      # (R,) [kg]
    load_node: np.ndarray     # (L,) int32
    load_force: np.ndarray    # (L, 2) full load [N]
    load_ramp: np.ndarray     # (L,) ramp time [s], 0 = not ramped
    load_sched_start: np.ndarray  # (L,) int32 first row in sched_*, -1 = no schedule
    load_sched_len: np.ndarray    # (L,) int32
    sched_t: np.ndarray       # (S,) schedule times [s]
    sched_f: np.ndarray       # (S,) schedule factors [-]
    gravity: np.ndarray       # (2,) [m/s²] (zeros when absent)
    restitution: float        # particle–particle Cr
    walls: dict | None        # {"box": (x0, y0, x1, y1) | None, "ground": y | None, "restitution": e}
    extra: dict = field(default_factory=dict)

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
    def has_yield(self):
        return bool(np.isfinite(self.yield_tension).any() or np.isfinite(self.yield_compression).any())

    def state(self) -> "State":
        return State(x=self.x0.copy(), v=np.where(self.support, 0.0, self.v0),
                     eps_p=np.zeros(self.n_rods), t=0.0)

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

    def external_force(self, t: float, with_gravity=True) -> np.ndarray:
        """(N, 2) nodal loads at time t [N] (plus gravity m·g)."""
        F = np.zeros((self.n_particles, 2))
        if self.n_loads:
            np.add.at(F, self.load_node, self.load_force * self.load_factor(t)[:, None])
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
        return t

    def load_scale(self, t=None) -> float:
        """Largest |external force| on a particle, gravity included [N] (full loads if t is None)."""
        t = self.settle_time if t is None else t
        F = self.external_force(max(t, self.settle_time) if t is None else t)
        return float(np.sqrt((F ** 2).sum(axis=1)).max()) if self.n_particles else 0.0

    def with_changes(self, **kw) -> "Model":
        return replace(self, **kw)


@dataclass
class State:
    """What a run integrates: positions, velocities, plastic strains, time."""
    x: np.ndarray      # (N, 2) [m]
    v: np.ndarray      # (N, 2) [m/s]
    eps_p: np.ndarray  # (R,) plastic strain [-]
    t: float           # [s]

    def copy(self):
        return State(self.x.copy(), self.v.copy(), self.eps_p.copy(), self.t)


def lumped_mass(n, own_mass, rod_nodes, rod_mass):
    m = np.array(own_mass, float, copy=True)
    if len(rod_nodes):
        np.add.at(m, rod_nodes[:, 0], 0.5 * rod_mass)
        np.add.at(m, rod_nodes[:, 1], 0.5 * rod_mass)
    return m


def build_model(scene: Scene) -> Model:
    n = len(scene.particle_ids)
    starts, lens, st, sf = [], [], [], []
    for ld in scene.loads:
        if ld["schedule"]:
            starts.append(len(st)); lens.append(len(ld["schedule"]))
            st += [p[0] for p in ld["schedule"]]; sf += [p[1] for p in ld["schedule"]]
        else:
            starts.append(-1); lens.append(0)
    L = len(scene.loads)
    return Model(
        name=scene.name, particle_ids=list(scene.particle_ids), rod_ids=list(scene.rod_ids),
        x0=scene.particle_pos.astype(float), v0=scene.particle_vel.astype(float),
        own_mass=scene.particle_mass.astype(float),
        mass=lumped_mass(n, scene.particle_mass, scene.rod_nodes, scene.rod_mass),
        radius=scene.particle_radius.astype(float), support=scene.particle_support.astype(bool),
        rod_nodes=scene.rod_nodes.astype(np.int32), rest_length=scene.rod_rest_length.astype(float),
        EA=scene.rod_EA.astype(float), yield_tension=scene.rod_yield_tension.astype(float),
        yield_compression=scene.rod_yield_compression.astype(float),
        damping=scene.rod_damping.astype(float), rod_mass=scene.rod_mass.astype(float),
        load_node=np.array([ld["node"] for ld in scene.loads], np.int32).reshape(L),
        load_force=np.array([ld["force"] for ld in scene.loads], float).reshape(L, 2),
        load_ramp=np.array([ld["ramp"] or 0.0 for ld in scene.loads], float).reshape(L),
        load_sched_start=np.array(starts, np.int32).reshape(L),
        load_sched_len=np.array(lens, np.int32).reshape(L),
        sched_t=np.array(st, float), sched_f=np.array(sf, float),
        gravity=np.array(scene.gravity if scene.gravity else (0.0, 0.0), float),
        restitution=float(scene.restitution), walls=scene.walls)
