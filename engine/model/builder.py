"""The one builder: particle, rod, load and moving-load tables → the arrays of a Model.

A `Tables` holds what a scene gives, row by row (a particle's position and own mass, a rod's ends,
EA, limits and mass, a load's node, force, ramp and schedule, a moving load's path …); `model_fields`
derives everything else, in one place:

  lumped masses      own mass + half of each attached rod's mass (`lumped_mass`)
  compression limit  min(yield_compression, Euler load) per rod (docs/numerics.md; a beam's Euler
                     load is inf: it buckles by its own bending)
  schedules          the fixed loads' schedule rows, then the moving loads', in sched_t / sched_f
  paths              each moving load's distances along its path from the reference positions
  cables             tension_only is None when no rod is a cable (no cable branch is compiled)
  frames             Beams (engine/model/beams.py) with the lumped rotational inertia, or None when
                     no rod is a beam and no particle has rz or inertia and no load a moment

`build_model(scene)` (engine/model/model.py) is `Model(**model_fields(scene_tables(scene)))`; the
window's edits (engine/model/edits.py) are `Model.from_tables(edited model.tables())`, so an edit
gives the model the loader gives for the scene with that edit. `tables_of` reads a model back
into its tables (the derived arrays are recomputed from them bit for bit).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from engine.model.beams import Beams, lumped_inertia

# Each table's columns and the value a new row takes when an edit does not give one (REQUIRED:
# the edit must give it). A column may be absent (None): euler_load without any EI, tension_only
# without cables, the frame columns (rz, own_inertia; is_beam, EI, release, plastic_moment;
# moment) without beams.
REQUIRED = object()
PARTICLE = {"ids": REQUIRED, "x0": REQUIRED, "v0": 0.0, "own_mass": 0.0, "radius": 0.0, "support": False,
            "rz": False, "own_inertia": 0.0}
ROD = {"ids": REQUIRED, "nodes": REQUIRED, "rest_length": REQUIRED, "EA": REQUIRED, "yield_tension": np.inf,
       "yield_compression": np.inf, "damping": 0.0, "mass": 0.0, "euler_load": np.inf,
       "tension_only": False, "is_beam": False, "EI": 0.0, "release": False, "plastic_moment": np.inf}
LOAD = {"node": REQUIRED, "force": REQUIRED, "ramp": 0.0, "schedule": None, "moment": 0.0}
MOVING = {"force": REQUIRED, "speed": REQUIRED, "start": 0.0, "ramp": 0.0, "schedule": None,
          "path": REQUIRED}


class Table:
    """Columns of one length: lists, or arrays with one row per entry (`None`: an absent column).
    Tables are values: `take`, `append` and `set` return a new table and leave this one as it is."""

    def __init__(self, spec, **columns):
        self.spec = spec
        self.cols = {k: columns.get(k) for k in spec}

    def __getitem__(self, key):
        return self.cols[key]

    def __len__(self):
        return next((len(v) for v in self.cols.values() if v is not None), 0)

    def take(self, rows) -> "Table":
        """Only the rows `rows` (indices, in the order given)."""
        rows = np.asarray(rows, int).reshape(-1)
        return Table(self.spec, **{k: None if v is None else [v[i] for i in rows] if isinstance(v, list)
                                   else v[rows] for k, v in self.cols.items()})

    def without(self, row) -> "Table":
        return self.take(np.flatnonzero(np.arange(len(self)) != row))

    def append(self, **row) -> "Table":
        """This table and one row more; a column not given takes its default, an absent column
        stays absent unless the row gives it a value other than its default."""
        unknown = set(row) - set(self.spec)
        if unknown:
            raise KeyError(f"no column {sorted(unknown)}")
        n, out = len(self), {}
        for k, col in self.cols.items():
            if k not in row and self.spec[k] is REQUIRED:
                raise KeyError(f"a new row needs '{k}'")
            value = row.get(k, self.spec[k])
            if col is None:
                if k not in row or np.array_equal(value, self.spec[k]):
                    out[k] = None
                    continue
                col = np.full((n,) + np.shape(value), self.spec[k])    # (a beam's release: (n, 2))
            if isinstance(col, list):
                out[k] = col + [value]
            else:
                new = np.broadcast_to(np.asarray(value, col.dtype), col.shape[1:])[None]
                out[k] = np.concatenate([col, new])
        return Table(self.spec, **out)

    def set(self, key, row, value) -> "Table":
        """Row `row`'s `key` to `value` (an absent column is made, the other rows at the default)."""
        col = self.cols[key]
        if isinstance(col, list):
            col = list(col)
        else:
            col = np.full(len(self), self.spec[key]) if col is None else col.copy()
        col[row] = value
        return self.replace(**{key: col})

    def replace(self, **columns) -> "Table":
        return Table(self.spec, **{**self.cols, **columns})


@dataclass(frozen=True)
class Tables:
    """A structure as its tables; events name rods by their index (row in `rods`)."""
    name: str
    dim: int
    particles: Table
    rods: Table
    loads: Table
    moving: Table
    gravity: np.ndarray         # (dim,) [m/s²]
    restitution: float
    walls: dict | None
    events: tuple = ()          # ((time [s], rod index), ...) in time order

    def with_changes(self, **kw) -> "Tables":
        return replace(self, **kw)

    def keep_rods(self, keep) -> "Tables":
        """Only the rods `keep` (a boolean mask or indices, in order); their events renumbered,
        the others' dropped."""
        sel = np.flatnonzero(keep) if np.asarray(keep).dtype == bool else np.asarray(keep, int).reshape(-1)
        new_index = {int(r): k for k, r in enumerate(sel)}
        return replace(self, rods=self.rods.take(sel),
                       events=tuple((t, new_index[r]) for t, r in self.events if r in new_index))

    def keep_particles(self, keep) -> "Tables":
        """Only the particles `keep` (a boolean mask): the rods, loads and moving loads on a
        particle left out go with it; the others' particle indices renumbered."""
        keep = np.asarray(keep, bool)
        remap = (np.cumsum(keep) - 1).astype(np.int32)
        nodes = np.asarray(self.rods["nodes"]).reshape(-1, 2)
        out = self.keep_rods(keep[nodes].all(axis=1))
        rods = out.rods.replace(nodes=remap[np.asarray(out.rods["nodes"]).reshape(-1, 2)])
        on = np.flatnonzero(keep[np.asarray(self.loads["node"], int)])
        loads = self.loads.take(on)
        loads = loads.replace(node=remap[np.asarray(loads["node"], int)])
        paths = self.moving["path"]
        mv = self.moving.take([q for q, p in enumerate(paths) if keep[np.asarray(p, int)].all()])
        mv = mv.replace(path=[remap[np.asarray(p, int)] for p in mv["path"]])
        return replace(out, particles=self.particles.take(np.flatnonzero(keep)), rods=rods,
                       loads=loads, moving=mv)


# -- the rules --------------------------------------------------------------------------------
def lumped_mass(n, own_mass, rod_nodes, rod_mass):
    """(N,) own mass + half of each attached rod's mass [kg]."""
    m = np.array(own_mass, float, copy=True)
    if len(rod_nodes):
        np.add.at(m, rod_nodes[:, 0], 0.5 * rod_mass)
        np.add.at(m, rod_nodes[:, 1], 0.5 * rod_mass)
    return m


def rod_lengths(pos, nodes) -> np.ndarray:
    """(R,) the distance between each rod's ends at positions `pos` [m]: a rod's rest length when
    none is given (the loader's rule, engine/model/scene.py, and a rod the window adds)."""
    nodes = np.asarray(nodes, int).reshape(-1, 2)
    return np.linalg.norm(pos[nodes[:, 1]] - pos[nodes[:, 0]], axis=1) if len(nodes) else np.zeros(0)


def row_norm(d) -> np.ndarray:
    """(K,) length of each row of d (K, 2 or 3), as np.hypot (so 2D is bit for bit hypot's)."""
    d = np.asarray(d, float)
    r = np.hypot(d[:, 0], d[:, 1])
    for k in range(2, d.shape[1]):
        r = np.hypot(r, d[:, k])
    return r


def path_distances(x0, nodes) -> np.ndarray:
    """(P,) cumulative distance along a path of particles from its first one [m]."""
    seg = row_norm(x0[nodes[1:]] - x0[nodes[:-1]]) if len(nodes) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(seg)])


def _schedule_rows(schedules, sched_t, sched_f):
    """(first row, length) of each schedule (None: -1, 0), its rows appended to sched_t/sched_f."""
    starts, lens = [], []
    for s in schedules:
        if s is not None and len(s):
            starts.append(len(sched_t)); lens.append(len(s))
            sched_t += [float(p[0]) for p in s]; sched_f += [float(p[1]) for p in s]
        else:
            starts.append(-1); lens.append(0)
    return np.array(starts, np.int32).reshape(-1), np.array(lens, np.int32).reshape(-1)


def model_fields(t: Tables) -> dict:
    """The `Model` keywords of the tables: their columns and what follows from them (above)."""
    p, r, ld, mv, dim = t.particles, t.rods, t.loads, t.moving, t.dim
    n, R, L, M = len(p), len(r), len(ld), len(mv)
    x0 = np.asarray(p["x0"], float).reshape(n, dim)
    nodes = np.asarray(r["nodes"], np.int32).reshape(R, 2)
    rest = np.asarray(r["rest_length"], float).reshape(R)
    rod_mass = np.asarray(r["mass"], float).reshape(R)
    euler = r["euler_load"]
    fyc = np.asarray(r["yield_compression"], float).reshape(R)
    if euler is not None:
        euler = np.asarray(euler, float).reshape(R)
        fyc = np.minimum(fyc, euler)
    cables = r["tension_only"]
    cables = np.asarray(cables, bool) if cables is not None and np.any(cables) else None
    sched_t, sched_f = [], []
    ls, ll = _schedule_rows(ld["schedule"] or [], sched_t, sched_f)
    ms, ml = _schedule_rows(mv["schedule"] or [], sched_t, sched_f)
    paths = [np.asarray(q, np.int32) for q in (mv["path"] or [])]
    fields = dict(
        name=t.name, dim=dim, particle_ids=list(p["ids"] or []), rod_ids=list(r["ids"] or []),
        x0=x0, v0=np.asarray(p["v0"], float).reshape(n, dim),
        own_mass=np.asarray(p["own_mass"], float).reshape(n),
        mass=lumped_mass(n, np.asarray(p["own_mass"], float).reshape(n), nodes, rod_mass),
        radius=np.asarray(p["radius"], float).reshape(n),
        support=np.asarray(p["support"], bool).reshape(n, dim),
        rod_nodes=nodes, rest_length=rest, EA=np.asarray(r["EA"], float).reshape(R),
        yield_tension=np.asarray(r["yield_tension"], float).reshape(R), yield_compression=fyc,
        euler_load=euler, damping=np.asarray(r["damping"], float).reshape(R), rod_mass=rod_mass,
        tension_only=cables,
        load_node=np.asarray(ld["node"], np.int32).reshape(L),
        load_force=np.asarray(ld["force"], float).reshape(L, dim),
        load_ramp=np.asarray(ld["ramp"], float).reshape(L), load_sched_start=ls, load_sched_len=ll,
        move_force=np.asarray(mv["force"], float).reshape(M, dim),
        move_speed=np.asarray(mv["speed"], float).reshape(M),
        move_start=np.asarray(mv["start"], float).reshape(M),
        move_ramp=np.asarray(mv["ramp"], float).reshape(M), move_sched_start=ms, move_sched_len=ml,
        move_path_start=np.array(np.cumsum([0] + [len(q) for q in paths])[:-1], np.int32).reshape(M),
        move_path_len=np.array([len(q) for q in paths], np.int32).reshape(M),
        path_node=np.array([i for q in paths for i in q], np.int32),
        path_s=np.array([s for q in paths for s in path_distances(x0, q)], float),
        sched_t=np.array(sched_t, float), sched_f=np.array(sched_f, float),
        gravity=np.asarray(t.gravity, float).reshape(dim), restitution=float(t.restitution),
        walls=t.walls, events=tuple((float(time), int(rod)) for time, rod in t.events),
        beams=_beams(t, nodes, rod_mass, rest))
    return fields


def _column(table, key, dtype, shape=()):
    """A frame column as an array, its default in every row where the table has none (a truss
    gaining its first beam, rz or moment has some frame columns and not the others)."""
    col = table[key]
    if col is None:
        return np.full((len(table),) + shape, table.spec[key], dtype)
    return np.array(col, dtype).reshape((len(table),) + shape)


def _beams(t, nodes, rod_mass, rest):
    """The frame part (`Beams`), or None when nothing in the tables is a frame's: no beam, no rz,
    no moment load, no own rotational inertia (the loader's rule, engine/model/beams.py)."""
    p, r, ld = t.particles, t.rods, t.loads
    is_beam, rz = _column(r, "is_beam", bool), _column(p, "rz", bool)
    own_j, moment = _column(p, "own_inertia", float), _column(ld, "moment", float)
    if not (is_beam.any() or rz.any() or np.any(moment) or np.any(own_j)):
        return None
    return Beams(is_beam=is_beam, EI=np.where(is_beam, _column(r, "EI", float), 0.0),
                 release=_column(r, "release", bool, (2,)),
                 plastic_moment=_column(r, "plastic_moment", float), rz=rz, own_inertia=own_j,
                 inertia=lumped_inertia(len(p), own_j, nodes, is_beam, rod_mass, rest),
                 load_moment=moment)


# -- into tables ------------------------------------------------------------------------------
def scene_tables(scene) -> Tables:
    """A validated scene (engine/model/scene.py) as tables: the loader's arrays, its loads and
    moving loads row by row, the Euler load π²EI/(k·L0)² of each rod with EI (`euler_loads`)."""
    dim = getattr(scene, "dim", 2)
    b = getattr(scene, "beams", None)
    rest = scene.rod_rest_length.astype(float)
    pe = euler_loads(scene)
    if b is not None and pe is not None:     # a beam buckles by its own bending, not by a cap
        pe = np.where(b["is_beam"], np.inf, pe)
    loads = scene.loads
    mov = getattr(scene, "moving_loads", None) or []
    cables = getattr(scene, "rod_tension_only", None)
    sched = lambda s: np.array(s, float).reshape(-1, 2) if s else None
    return Tables(
        name=scene.name, dim=dim,
        particles=Table(PARTICLE, ids=list(scene.particle_ids), x0=scene.particle_pos.astype(float),
                        v0=scene.particle_vel.astype(float), own_mass=scene.particle_mass.astype(float),
                        radius=scene.particle_radius.astype(float),
                        support=scene.particle_support.astype(bool),
                        rz=None if b is None else b["rz"], own_inertia=None if b is None else b["inertia"]),
        rods=Table(ROD, ids=list(scene.rod_ids), nodes=scene.rod_nodes.astype(np.int32), rest_length=rest,
                   EA=scene.rod_EA.astype(float), yield_tension=scene.rod_yield_tension.astype(float),
                   yield_compression=scene.rod_yield_compression.astype(float),
                   damping=scene.rod_damping.astype(float), mass=scene.rod_mass.astype(float),
                   euler_load=pe, tension_only=None if cables is None else np.asarray(cables, bool),
                   is_beam=None if b is None else b["is_beam"],
                   EI=None if b is None else np.where(b["is_beam"], scene.rod_EI, 0.0),
                   release=None if b is None else b["release"],
                   plastic_moment=None if b is None else b["plastic_moment"]),
        loads=Table(LOAD, node=np.array([q["node"] for q in loads], np.int32).reshape(len(loads)),
                    force=np.array([q["force"] for q in loads], float).reshape(len(loads), dim),
                    ramp=np.array([q["ramp"] or 0.0 for q in loads], float).reshape(len(loads)),
                    schedule=[sched(q["schedule"]) for q in loads],
                    moment=None if b is None else b["load_moment"]),
        moving=Table(MOVING, force=np.array([q["force"] for q in mov], float).reshape(len(mov), dim),
                     speed=np.array([q["speed"] for q in mov], float).reshape(len(mov)),
                     start=np.array([q["start"] for q in mov], float).reshape(len(mov)),
                     ramp=np.array([q.get("ramp") or 0.0 for q in mov], float).reshape(len(mov)),
                     schedule=[sched(q.get("schedule")) for q in mov],
                     path=[np.asarray(q["path"], np.int32) for q in mov]),
        gravity=np.array(scene.gravity if scene.gravity else (0.0,) * dim, float),
        restitution=float(scene.restitution), walls=scene.walls,
        events=tuple((float(e["time"]), int(e["rod"])) for e in getattr(scene, "events", ()) or ()))


def euler_loads(scene):
    """(R,) Euler load P_E = π²EI/(k·L0)² [N] (inf where the rod has no EI), or None when the
    scene has no EI column: a pinned–pinned rod of effective length k·L0 buckles there, and in
    this axial model it then carries P_E, elastic–perfectly plastic (docs/numerics.md)."""
    EI = getattr(scene, "rod_EI", None)
    if EI is None:
        return None
    k, L = scene.rod_buckling_k, scene.rod_rest_length
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(EI), np.pi ** 2 * EI / (k * L) ** 2, np.inf)


def tables_of(model) -> Tables:
    """A model's tables (`model_fields` of them gives its arrays again). The masses are lumped
    again from own and rod masses: a static-mode model's relaxation masses (`mass` with
    `body_mass`, engine/run/relaxation.py) are not in the tables."""
    m = model
    b, dim = m.beams, m.dim

    def schedules(starts, lens):
        return [None if s0 < 0 else np.stack([m.sched_t[s0:s0 + k], m.sched_f[s0:s0 + k]], axis=1)
                for s0, k in zip(starts, lens)]
    R = m.n_rods
    return Tables(
        name=m.name, dim=dim,
        particles=Table(PARTICLE, ids=list(m.particle_ids), x0=m.x0, v0=m.v0, own_mass=m.own_mass,
                        radius=m.radius, support=m.support, rz=None if b is None else b.rz,
                        own_inertia=None if b is None else b.own_inertia),
        rods=Table(ROD, ids=list(m.rod_ids), nodes=m.rod_nodes, rest_length=m.rest_length, EA=m.EA,
                   yield_tension=m.yield_tension, yield_compression=m.yield_compression,
                   damping=m.damping, mass=m.rod_mass,
                   euler_load=None if m.euler_load is None or len(m.euler_load) != R else m.euler_load,
                   tension_only=m.tension_only, is_beam=None if b is None else b.is_beam,
                   EI=None if b is None else b.EI, release=None if b is None else b.release,
                   plastic_moment=None if b is None else b.plastic_moment),
        loads=Table(LOAD, node=m.load_node, force=m.load_force.reshape(-1, dim), ramp=m.load_ramp,
                    schedule=schedules(m.load_sched_start, m.load_sched_len),
                    moment=None if b is None else b.load_moment),
        moving=Table(MOVING, force=m.move_force.reshape(-1, dim), speed=m.move_speed, start=m.move_start,
                     ramp=m.move_ramp, schedule=schedules(m.move_sched_start, m.move_sched_len),
                     path=[np.asarray(q, np.int32) for q in m.moving_paths()]),
        gravity=m.gravity, restitution=m.restitution, walls=m.walls, events=tuple(m.events))
