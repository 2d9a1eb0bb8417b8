"""Load and validate an `fpm-scene/1` YAML file (docs/scene-format.md).

Everything is checked before anything runs. A problem raises `SceneError` whose text is one line:
``<file>: <place>: <what is wrong>``, e.g. ``truss.yaml: rods[3].nodes[1]: unknown particle 'E'``.

The result is a `Scene`: plain Python/NumPy data (ids, positions, per-rod properties already
resolved from materials and overrides). The builder in `model.py` turns it into a `Model`.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from engine.model import beams, limits
from engine.model.builder import rod_lengths

FORMAT = "fpm-scene/1"
INTEGRATORS = ("taylor2", "verlet", "euler")
PRECISIONS = ("f64", "f32")
EFFECTS = ("gravity", "loads", "rods", "plasticity", "damping", "collisions", "walls")
ROD_PROPS = ("EA", "yield_tension", "yield_compression", "damping", "mass_per_length", "mass",
             "rest_length", "EI", "buckling_k", "tension_only") + beams.ROD_KEYS
NODE_QUANTITIES = ("displacement", "position", "velocity", "reaction")
ROD_QUANTITIES = ("force", "strain", "plastic_strain", "length")

# YAML 1.2 core-schema floats. PyYAML (YAML 1.1) reads `2.0e8` and `1e5` as strings; numeric
# fields accept such strings when they match this pattern, so `EA: 2.0e8` is a number.
_FLOAT12 = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$")


class SceneError(ValueError):
    """A scene that cannot run; str() is the one-line message for the user."""


@dataclass
class Scene:
    """A validated scene. Arrays are NumPy, SI units; index order = particle/rod order."""
    path: str
    name: str
    description: str
    dt: object                      # "auto" or float [s]
    integrator: str
    precision: str
    duration: float                 # [s]
    stop: str | None                # None or "equilibrium"
    tolerance: float
    mode: str                       # "dynamic" | "static"
    effects: tuple | None           # names given by the scene, or None (inferred)
    gravity: tuple | None           # (gx, gy) or (gx, gy, gz) [m/s²]
    particle_ids: list
    particle_pos: np.ndarray        # (N, dim) [m]
    particle_vel: np.ndarray        # (N, dim) [m/s]
    particle_mass: np.ndarray       # (N,) own mass [kg], before the rods' halves are added
    particle_radius: np.ndarray     # (N,) [m], 0 = no collisions
    particle_support: np.ndarray    # (N, dim) bool, True = component restrained
    rod_ids: list
    rod_nodes: np.ndarray           # (R, 2) int, particle indices
    rod_EA: np.ndarray              # (R,) [N]
    rod_yield_tension: np.ndarray   # (R,) [N], inf = elastic
    rod_yield_compression: np.ndarray  # (R,) [N], inf = elastic
    rod_damping: np.ndarray         # (R,) [N s/m]
    rod_mass: np.ndarray            # (R,) [kg] (explicit mass, or mass_per_length × rest length)
    rod_rest_length: np.ndarray     # (R,) [m]
    loads: list                     # dicts: node (index), force (dim,) [N], ramp [s] | None, schedule [(t, factor)] | None
    restitution: float              # particle–particle coefficient of restitution
    walls: dict | None              # {"box": (x0, y0, x1, y1) or (x0, y0, z0, x1, y1, z1) | None, "ground": y | None, "restitution": e}
    history_every: int
    probes: list                    # dicts: kind ("node"|"rod"), index, id, quantity
    view: dict = field(default_factory=dict)
    materials: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)  # the parsed YAML (for saving edits back)
    moving_loads: list = field(default_factory=list)  # dicts: path (indices), force, speed [m/s], start [s], ramp, schedule
    rod_EI: np.ndarray | None = None        # (R,) bending stiffness [N m²], inf = not given (no buckling)
    rod_buckling_k: np.ndarray | None = None  # (R,) effective-length factor k [-] (default 1)
    dim: int = 2                    # 2 (planar) or 3 (spatial): the width of every vector above
    rod_tension_only: np.ndarray | None = None  # (R,) bool: a cable (no force when slack)
    events: list = field(default_factory=list)  # dicts: time [s], rod (index), id; in time order
    beams: dict | None = None       # frames (engine/model/beams.py.scene_arrays), None without beams

    @property
    def particle_index(self):
        return {pid: i for i, pid in enumerate(self.particle_ids)}

    @property
    def rod_index(self):
        return {rid: i for i, rid in enumerate(self.rod_ids)}


class Ctx:
    """Error reporting with the file name and a place path."""

    def __init__(self, path):
        self.file = os.path.basename(path) if path else "<scene>"
        self.dim = 2              # set from the scene's `dimension` before any vector is read

    def fail(self, place, msg):
        text = f"{self.file}: {place}: {msg}" if place else f"{self.file}: {msg}"
        # always one line, whatever the scene's keys or texts contain
        raise SceneError(text.replace("\r", "\\r").replace("\n", "\\n"))

    # -- typed readers -------------------------------------------------------------------------
    def mapping(self, v, place):
        if not isinstance(v, dict):
            self.fail(place, f"expected a mapping (key: value), got {_kind(v)}")
        return v

    def keys(self, d, place, allowed, required=()):
        for k in d:
            if not isinstance(k, str) or k not in allowed:
                close = [a for a in allowed if isinstance(k, str) and _similar(k, a)]
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                shown = str(k).replace("\n", "\\n").replace("\r", "\\r")
                self.fail(_join(place, str(k)), f"unknown key '{shown}'{hint}; allowed: {', '.join(allowed)}")
        for k in required:
            if k not in d:
                self.fail(place, f"missing required key '{k}'")

    def number(self, v, place, positive=False, nonneg=False):
        if isinstance(v, str) and _FLOAT12.match(v.strip()):
            v = float(v)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(place, f"expected a number, got {_kind(v)}")
        try:
            v = float(v)
        except OverflowError:
            self.fail(place, "must be a finite number, got an integer too large for a float")
        if not math.isfinite(v):
            self.fail(place, f"must be a finite number, got {v}")
        if positive and v <= 0:
            self.fail(place, f"must be positive, got {v:g}")
        if nonneg and v < 0:
            self.fail(place, f"must not be negative, got {v:g}")
        return v

    def integer(self, v, place, minimum=None):
        if isinstance(v, str) and _FLOAT12.match(v.strip()):
            v = float(v)            # YAML 1.2: 1e3 is a number, integral here
        if isinstance(v, bool) or not isinstance(v, int):
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            else:
                self.fail(place, f"expected a whole number, got {_kind(v)}")
        if minimum is not None and v < minimum:
            self.fail(place, f"must be at least {minimum}, got {v}")
        return v

    def vec2(self, v, place):
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            self.fail(place, f"expected a pair [x, y], got {_kind(v)}")
        return (self.number(v[0], f"{place}[0]"), self.number(v[1], f"{place}[1]"))

    def vec(self, v, place):
        """A position/velocity/force/gravity vector: two numbers, or three in a 3D scene."""
        if self.dim == 2:
            if not isinstance(v, (list, tuple)) or len(v) != 2:
                self.fail(place, f"expected a pair [x, y], got {_kind(v)}" + _dim_hint(self, v, 3))
            return self.vec2(v, place)
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            self.fail(place, f"expected three numbers [x, y, z] (the scene has dimension: 3), "
                      f"got {_kind(v)}")
        return tuple(self.number(v[q], f"{place}[{q}]") for q in range(3))

    def string(self, v, place, choices=None):
        if not isinstance(v, str):
            self.fail(place, f"expected text, got {_kind(v)}")
        if choices is not None and v not in choices:
            self.fail(place, f"'{v}' is not one of: {', '.join(choices)}")
        return v

    def ident(self, v, place):
        if isinstance(v, bool) or not isinstance(v, (str, int)):
            self.fail(place, f"an id must be text, got {_kind(v)}")
        v = str(v)
        if not v or any(c in v for c in "\n\r"):
            self.fail(place, "an id must be a non-empty single-line text")
        return v

    def seq(self, v, place):
        if v is None:
            return []
        if not isinstance(v, list):
            self.fail(place, f"expected a list, got {_kind(v)}")
        return v


def _kind(v):
    if v is None:
        return "nothing (null)"
    if isinstance(v, bool):
        return f"a boolean ({v})"
    if isinstance(v, str):
        return f"text {v[:40]!r}"   # repr: a newline in the text never breaks the one-line message
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    return f"{type(v).__name__} {v!r}"[:60]


def _dim_hint(ctx, v, n3):
    """'; …' telling a 2D scene's author that a 3D-sized list (n3 entries) needs `dimension: 3`."""
    if ctx.dim == 2 and isinstance(v, (list, tuple)) and len(v) == n3:
        return "; a 3D scene needs 'dimension: 3' at the top level"
    return ""


def _join(place, key):
    key = key.replace("\n", "\\n").replace("\r", "\\r")
    return f"{place}.{key}" if place else key


def _similar(a, b):
    """Cheap typo detector: same letters give or take one (for 'did you mean')."""
    a, b = a.lower(), b.lower()
    if abs(len(a) - len(b)) > 1 or a == b:
        return False
    i = 0
    while i < min(len(a), len(b)) and a[i] == b[i]:
        i += 1
    return a[i + 1:] == b[i:] or a[i:] == b[i + 1:] or a[i + 1:] == b[i + 1:]


TOP_KEYS = ("format", "name", "description", "dimension", "simulation", "effects", "gravity",
            "materials", "particles", "rods", "loads", "collisions", "walls", "history", "view",
            "arrays", "events")
SIM_KEYS = ("dt", "integrator", "precision", "duration", "stop", "tolerance", "mode")
PARTICLE_KEYS = ("id", "pos", "vel", "mass", "radius", "support", "inertia")
ROD_KEYS = ("id", "nodes", "material") + ROD_PROPS
MATERIAL_KEYS = tuple(k for k in ROD_PROPS if k not in ("rest_length", "release"))
LOAD_KEYS = ("node", "force", "moment", "ramp", "schedule", "moving")
MOVING_KEYS = ("path", "speed", "start")
VIEW_KEYS = ("scale", "force_unit", "labels", "ghost", "title", "size", "fps", "frames", "camera")
AXES = "xyz"


def load_scene(path, text=None) -> Scene:
    """Read and validate a scene file. Raises SceneError (one line) on any problem."""
    ctx = Ctx(path)
    if text is None:
        text = limits.decode_text(ctx, limits.read_scene_text(ctx, path), "a YAML scene")
    doc = limits.parse_yaml(ctx, text)     # YAML 1.2 core schema, aliases bounded
    try:
        return parse_scene(doc, path, ctx)
    except RecursionError:
        ctx.fail("", "not a usable scene: nested too deeply")


def parse_scene(doc, path="<scene>", ctx=None) -> Scene:
    """A validated `Scene` from the parsed YAML, one section at a time (docs/scene-format.md)."""
    ctx = ctx or Ctx(path)
    name, description = _header(ctx, doc, path)          # also sets ctx.dim from `dimension`
    sim = _simulation(ctx, doc.get("simulation"))
    effects = _effects(ctx, doc.get("effects"))
    gravity = ctx.vec(doc["gravity"], "gravity") if doc.get("gravity") is not None else None
    mats = _materials(ctx, doc.get("materials"))
    arr = _load_arrays(ctx, doc.get("arrays"), path, list(mats))
    p = _particles(ctx, doc.get("particles"), arr)
    r = _rods(ctx, doc.get("rods"), arr, mats, p)
    loads, moving = _loads(ctx, doc.get("loads"), p, sim["mode"])
    restitution = _collisions(ctx, doc.get("collisions"))
    walls = _walls(ctx, doc.get("walls"))
    every, probes = _history(ctx, doc.get("history"), p["pindex"], r["ids"])
    view = _view(ctx, doc.get("view"))
    events = _events(ctx, doc.get("events"), r["ids"], sim["mode"])
    _check_masses(ctx, p, r, gravity)
    frame = beams.scene_arrays(ctx, p, r, loads, p["n0"])
    return Scene(path=path, name=name, description=description, **sim,
                 effects=effects, gravity=gravity, particle_ids=p["ids"], particle_pos=p["pos"],
                 particle_vel=p["vel"], particle_mass=p["mass"], particle_radius=p["radius"],
                 particle_support=p["support"], rod_ids=r["ids"], rod_nodes=r["nodes"],
                 rod_EA=r["EA"], rod_yield_tension=r["fyt"], rod_yield_compression=r["fyc"],
                 rod_damping=r["damping"], rod_mass=r["mass"], rod_rest_length=r["rest"],
                 loads=loads, restitution=restitution, walls=walls, history_every=every,
                 probes=probes, view=view, materials=mats, raw=doc, moving_loads=moving,
                 rod_EI=r["EI"], rod_buckling_k=r["k"], dim=ctx.dim,
                 rod_tension_only=r["tension_only"], events=events, beams=frame)


def _header(ctx, doc, path):
    """format, name, description, dimension (2 or 3; kept on ctx for every vector read after)."""
    ctx.mapping(doc, "")
    ctx.keys(doc, "", TOP_KEYS, required=("format",))
    if doc.get("format") != FORMAT:
        ctx.fail("format", f"expected '{FORMAT}', got {_kind(doc.get('format'))}")
    if "dimension" in doc:
        dim = doc["dimension"]
        if isinstance(dim, bool) or dim not in (2, 3):
            ctx.fail("dimension", f"expected 2 or 3, got {_kind(dim)}")
        ctx.dim = int(dim)
    name = doc.get("name", os.path.splitext(os.path.basename(path))[0] if path else "scene")
    name = ctx.string(name, "name") if not isinstance(name, (int, float)) else str(name)
    description = ctx.string(doc.get("description", "") or "", "description")
    return name, description


def _simulation(ctx, sim):
    sim = ctx.mapping(sim or {}, "simulation")
    ctx.keys(sim, "simulation", SIM_KEYS)
    dt = sim.get("dt", "auto")
    if dt != "auto":
        dt = ctx.number(dt, "simulation.dt", positive=True)
    stop = sim.get("stop")
    if stop is not None:
        stop = ctx.string(stop, "simulation.stop", ("equilibrium", "duration"))
        stop = None if stop == "duration" else stop
    return dict(
        dt=dt,
        integrator=ctx.string(sim.get("integrator", "verlet"), "simulation.integrator", INTEGRATORS),
        precision=ctx.string(sim.get("precision", "f64"), "simulation.precision", PRECISIONS),
        duration=ctx.number(sim.get("duration", 1.0), "simulation.duration", positive=True),
        stop=stop,
        tolerance=ctx.number(sim.get("tolerance", 1e-6), "simulation.tolerance", positive=True),
        mode=ctx.string(sim.get("mode", "dynamic"), "simulation.mode", ("dynamic", "static")))


def _effects(ctx, effects):
    if effects is None:
        return None
    effects = ctx.seq(effects, "effects")
    for k, e in enumerate(effects):
        ctx.string(e, f"effects[{k}]", EFFECTS)
    return tuple(sorted(set(effects)))


def _materials(ctx, materials):
    materials = ctx.mapping(materials or {}, "materials")
    mats = {}
    for mname, m in materials.items():
        place = f"materials.{mname}"
        ctx.mapping(m, place)
        ctx.keys(m, place, MATERIAL_KEYS)
        mats[str(mname)] = {k: rod_prop(ctx, k, v, f"{place}.{k}") for k, v in m.items()}
    return mats


def _particles(ctx, plist, arr):
    """The particles from `arrays:` (ids p<i>) and then the listed ones, as (N, dim) arrays."""
    plist = ctx.seq(plist, "particles")
    d = ctx.dim
    n0 = len(arr["pos"])
    n = n0 + len(plist)
    ids = [f"p{i}" for i in range(n0)]
    pos = np.zeros((n, d)); vel = np.zeros((n, d)); mass = np.zeros(n); rad = np.zeros(n)
    sup = np.zeros((n, d), bool)
    rz, inertia = np.zeros(n, bool), np.zeros(n)     # frames: rotational support and inertia
    if n0:
        pos[:n0] = arr["pos"]; vel[:n0] = arr["vel"]; mass[:n0] = arr["mass"]
        rad[:n0] = arr["radius"]; sup[:n0] = arr["support"]
    seen = set(ids)
    for k, p in enumerate(plist):
        place = f"particles[{k}]"
        ctx.mapping(p, place)
        ctx.keys(p, place, PARTICLE_KEYS, required=("id", "pos"))
        pid = ctx.ident(p["id"], f"{place}.id")
        if pid in seen:
            ctx.fail(f"{place}.id", f"duplicate particle id '{pid}'")
        seen.add(pid)
        i = n0 + k
        ids.append(pid)
        pos[i] = ctx.vec(p["pos"], f"{place}.pos")
        if "vel" in p:
            vel[i] = ctx.vec(p["vel"], f"{place}.vel")
        if "mass" in p:
            mass[i] = ctx.number(p["mass"], f"{place}.mass", nonneg=True)
        if "radius" in p:
            rad[i] = ctx.number(p["radius"], f"{place}.radius", nonneg=True)
        if "support" in p:
            v, rz[i] = beams.take_rz(ctx, p["support"], f"{place}.support")
            sup[i] = _support(ctx, v, f"{place}.support")
        if "inertia" in p:
            inertia[i] = ctx.number(p["inertia"], f"{place}.inertia", nonneg=True)
    limits.check_positions(ctx, pos, n0)
    return dict(ids=ids, pos=pos, vel=vel, mass=mass, radius=rad, support=sup, n0=n0, rz=rz, inertia=inertia,
                pindex={pid: i for i, pid in enumerate(ids)})


def _rods(ctx, rlist, arr, mats, p):
    """The rods from `arrays:` (ids r<j>) and then the listed ones: end indices, and every
    property resolved from material, override and default; checked per rod (vectorised)."""
    rlist = ctx.seq(rlist, "rods")
    ids, pos, pindex = p["ids"], p["pos"], p["pindex"]
    r0 = len(arr["rod_nodes"])
    nr = r0 + len(rlist)
    rod_ids = [f"r{j}" for j in range(r0)]
    nodes = np.zeros((nr, 2), np.int64)
    props = {k: np.full(nr, np.nan) for k in ROD_PROPS}
    if r0:
        nodes[:r0] = arr["rod_nodes"]
        for j_mat, mname in enumerate(mats):
            sel = arr["rod_material"] == j_mat
            for k, v in mats[mname].items():
                props[k][:r0][sel] = v
    rseen = set(rod_ids)
    for k, r in enumerate(rlist):
        place = f"rods[{k}]"
        ctx.mapping(r, place)
        ctx.keys(r, place, ROD_KEYS, required=("nodes",))
        rid = ctx.ident(r.get("id", f"rod{k}"), f"{place}.id")
        if rid in rseen:
            ctx.fail(f"{place}.id", f"duplicate rod id '{rid}'")
        rseen.add(rid)
        rod_ids.append(rid)
        j = r0 + k
        nd = r["nodes"]
        if not isinstance(nd, list) or len(nd) != 2:
            ctx.fail(f"{place}.nodes", f"expected two particle ids [A, B], got {_kind(nd)}")
        for e in (0, 1):
            nid = ctx.ident(nd[e], f"{place}.nodes[{e}]")
            if nid not in pindex:
                ctx.fail(f"{place}.nodes[{e}]", f"unknown particle '{nid}'")
            nodes[j, e] = pindex[nid]
        if nodes[j, 0] == nodes[j, 1]:
            ctx.fail(f"{place}.nodes", f"rod '{rid}' joins particle '{ids[nodes[j, 0]]}' to itself")
        if "material" in r:
            mname = ctx.ident(r["material"], f"{place}.material")
            if mname not in mats:
                ctx.fail(f"{place}.material", f"unknown material '{mname}'"
                         + (f"; defined: {', '.join(mats)}" if mats else "; no materials defined"))
            for key, v in mats[mname].items():
                props[key][j] = v
        for key in ROD_PROPS:
            if key in r:
                props[key][j] = rod_prop(ctx, key, r[key], f"{place}.{key}")
    return _rod_properties(ctx, props, nodes, pos, rod_ids, r0, ids)


def _rod_properties(ctx, props, nodes, pos, rod_ids, r0, ids):
    """Defaults and per-rod checks, vectorised for large models: rest length (the initial
    distance unless given), positive EA, mass, yield limits (inf = elastic), damping, EI, k."""
    geo = rod_lengths(pos, nodes)
    limits.check_rods(ctx, rod_ids, nodes, pos, geo, r0, ids)
    rest = np.where(np.isnan(props["rest_length"]), geo, props["rest_length"])
    for j in np.flatnonzero(~(rest > 0)):
        ctx.fail(f"rods[{j - r0}]" if j >= r0 else f"arrays.rod_nodes[{j}]",
                 f"rod '{rod_ids[j]}' has zero length (both ends at {tuple(pos[nodes[j, 0]])})")
    ea = props["EA"]
    for j in np.flatnonzero(~(ea > 0)):
        place = f"rods[{j - r0}]" if j >= r0 else f"arrays (rod '{rod_ids[j]}')"
        ctx.fail(f"{place}.EA", f"rod '{rod_ids[j]}' needs a positive axial stiffness EA [N]"
                 + ("" if np.isnan(ea[j]) else f", got {ea[j]:g}"))
    mpl = np.nan_to_num(props["mass_per_length"], nan=0.0)
    return dict(
        ids=rod_ids, nodes=nodes, r0=r0, geo=geo, rest=rest, EA=ea,
        mass=np.where(np.isnan(props["mass"]), mpl * rest, props["mass"]),
        fyt=np.where(np.isnan(props["yield_tension"]), np.inf, props["yield_tension"]),
        fyc=np.where(np.isnan(props["yield_compression"]), np.inf, props["yield_compression"]),
        damping=np.nan_to_num(props["damping"], nan=0.0),
        EI=np.where(np.isnan(props["EI"]), np.inf, props["EI"]),
        k=np.where(np.isnan(props["buckling_k"]), 1.0, props["buckling_k"]),
        tension_only=props["tension_only"] == 1.0,
        beam=beams.rod_arrays(ctx, props, rod_ids, r0))


def _loads(ctx, llist, p, mode):
    """Fixed nodal loads and moving loads (docs/scene-format.md)."""
    ids, pindex, pos = p["ids"], p["pindex"], p["pos"]
    loads, moving = [], []
    for k, ld in enumerate(ctx.seq(llist, "loads")):
        place = f"loads[{k}]"
        ctx.mapping(ld, place)
        if "moving" in ld:
            moving.append(_moving_load(ctx, ld, place, ids, pindex, pos, mode))
            continue
        ctx.keys(ld, place, LOAD_KEYS, required=("node",) if "moment" in ld else ("node", "force"))
        nid = ctx.ident(ld["node"], f"{place}.node")
        if nid not in pindex:
            ctx.fail(f"{place}.node", f"unknown particle '{nid}'")
        item = {"node": pindex[nid], "ramp": None, "schedule": None,
                "force": ctx.vec(ld["force"], f"{place}.force") if "force" in ld else (0.0,) * ctx.dim}
        if "moment" in ld:
            if ctx.dim != 2:
                ctx.fail(f"{place}.moment", "a nodal moment belongs to a planar (dimension: 2) frame")
            item["moment"] = ctx.number(ld["moment"], f"{place}.moment")
        _load_scaling(ctx, ld, place, item)
        loads.append(item)
    return loads, moving


def _collisions(ctx, col):
    col = ctx.mapping(col or {}, "collisions")
    ctx.keys(col, "collisions", ("restitution",))
    restitution = ctx.number(col.get("restitution", 1.0), "collisions.restitution", nonneg=True)
    if restitution > 1:
        ctx.fail("collisions.restitution", f"must be between 0 and 1, got {restitution:g}")
    return restitution


def _walls(ctx, w):
    """`walls: {box, ground, restitution}`: box [xmin, ymin, xmax, ymax] in 2D,
    [xmin, ymin, zmin, xmax, ymax, zmax] in 3D; ground a height along the last axis (y, or z)."""
    if w is None:
        return None
    w = ctx.mapping(w, "walls")
    ctx.keys(w, "walls", ("box", "ground", "restitution"))
    d = ctx.dim
    shape = "[xmin, ymin, xmax, ymax]" if d == 2 else "[xmin, ymin, zmin, xmax, ymax, zmax]"
    box = None
    if "box" in w:
        b = w["box"]
        if not isinstance(b, list) or len(b) != 2 * d:
            ctx.fail("walls.box", f"expected {shape}, got {_kind(b)}" + _dim_hint(ctx, b, 6))
        box = tuple(ctx.number(b[q], f"walls.box[{q}]") for q in range(2 * d))
        if any(box[d + q] <= box[q] for q in range(d)):
            ctx.fail("walls.box", "needs " + " and ".join(f"{a}max > {a}min" for a in AXES[:d]))
    ground = ctx.number(w["ground"], "walls.ground") if "ground" in w else None
    e = ctx.number(w.get("restitution", 1.0), "walls.restitution", nonneg=True)
    if e > 1:
        ctx.fail("walls.restitution", f"must be between 0 and 1, got {e:g}")
    if box is None and ground is None:
        ctx.fail("walls", f"give a 'box' {shape} or a 'ground' height")
    return {"box": box, "ground": ground, "restitution": e}


def _history(ctx, hist, pindex, rod_ids):
    hist = ctx.mapping(hist or {}, "history")
    ctx.keys(hist, "history", ("every", "probes"))
    every = ctx.integer(hist.get("every", 100), "history.every", minimum=1)
    rindex = {rid: j for j, rid in enumerate(rod_ids)}
    probes = []
    for k, pr in enumerate(ctx.seq(hist.get("probes"), "history.probes")):
        place = f"history.probes[{k}]"
        ctx.mapping(pr, place)
        ctx.keys(pr, place, ("node", "rod", "quantity"), required=("quantity",))
        if ("node" in pr) == ("rod" in pr):
            ctx.fail(place, "name exactly one of 'node' or 'rod'")
        if "node" in pr:
            nid = ctx.ident(pr["node"], f"{place}.node")
            if nid not in pindex:
                ctx.fail(f"{place}.node", f"unknown particle '{nid}'")
            q = ctx.string(pr["quantity"], f"{place}.quantity", NODE_QUANTITIES)
            probes.append({"kind": "node", "index": pindex[nid], "id": nid, "quantity": q})
        else:
            rid = ctx.ident(pr["rod"], f"{place}.rod")
            if rid not in rindex:
                ctx.fail(f"{place}.rod", f"unknown rod '{rid}'")
            q = ctx.string(pr["quantity"], f"{place}.quantity", ROD_QUANTITIES)
            probes.append({"kind": "rod", "index": rindex[rid], "id": rid, "quantity": q})
    return every, probes


def _view(ctx, view):
    view = ctx.mapping(view or {}, "view")
    ctx.keys(view, "view", VIEW_KEYS)
    if "camera" in view and ctx.dim != 3:
        ctx.fail("view.camera", "a camera needs a 3D scene ('dimension: 3' at the top level)")
    return limits.validate_view(ctx, view)


def _check_masses(ctx, p, r, gravity):
    """Physical consistency: every particle not fully supported has mass; the start is finite."""
    n0, sup, ids = p["n0"], p["support"], p["ids"]
    total = p["mass"].copy()
    if len(r["nodes"]):
        np.add.at(total, r["nodes"][:, 0], 0.5 * r["mass"])
        np.add.at(total, r["nodes"][:, 1], 0.5 * r["mass"])
    for i in np.flatnonzero((total <= 0) & ~sup.all(axis=1)):
        place = f"particles[{i - n0}]" if i >= n0 else "arrays.particle_mass"
        ctx.fail(place, f"particle '{ids[i]}' has no mass (give it 'mass' or its rods "
                 "'mass_per_length') and is not fully supported")
    _check_start_finite(ctx, n0, r["r0"], total, p["vel"], r["mass"], r["EA"], r["geo"], r["rest"],
                        gravity, p["pos"], r["nodes"])


def _events(ctx, elist, rod_ids, mode):
    """`events: [{time: T, remove: ROD}]`: sudden member loss (see docs/dynamics.md). Returned in
    time order (stable for equal times): dicts time [s], rod (index), id."""
    elist = ctx.seq(elist, "events")
    if elist and mode == "static":
        ctx.fail("events", "an event happens at a time; it needs simulation.mode: dynamic (static "
                 "mode relaxes to one equilibrium and has no physical time)")
    rindex = {rid: j for j, rid in enumerate(rod_ids)}
    out, seen = [], {}
    for k, ev in enumerate(elist):
        place = f"events[{k}]"
        ctx.mapping(ev, place)
        ctx.keys(ev, place, ("time", "remove"), required=("time", "remove"))
        t = ctx.number(ev["time"], f"{place}.time", nonneg=True)
        rid = ctx.ident(ev["remove"], f"{place}.remove")
        if rid not in rindex:
            ctx.fail(f"{place}.remove", f"unknown rod '{rid}'")
        if rid in seen:
            ctx.fail(f"{place}.remove", f"rod '{rid}' is already removed by events[{seen[rid]}]")
        seen[rid] = k
        out.append({"time": t, "rod": rindex[rid], "id": rid})
    return sorted(out, key=lambda e: e["time"])


def _moving_load(ctx, ld, place, ids, pindex, pos, mode="dynamic"):
    """`{moving: {path: [A, B, …], speed, start}, force, ramp | schedule}` (docs/scene-format.md): a load
    travelling along particles joined by straight segments. Returns the loader's dict."""
    ctx.keys(ld, place, ("moving", "force", "ramp", "schedule"), required=("force",))
    if mode == "static":
        ctx.fail(f"{place}.moving", "a moving load needs simulation.mode: dynamic (static mode "
                 "relaxes to the equilibrium under the final loads, when it has left its path)")
    mv = ctx.mapping(ld["moving"], f"{place}.moving")
    ctx.keys(mv, f"{place}.moving", MOVING_KEYS, required=("path", "speed"))
    path = mv["path"]
    if not isinstance(path, list) or len(path) < 2:
        ctx.fail(f"{place}.moving.path", f"expected a list of at least two particle ids, got {_kind(path)}")
    nodes = []
    for q, nid in enumerate(path):
        nid = ctx.ident(nid, f"{place}.moving.path[{q}]")
        if nid not in pindex:
            ctx.fail(f"{place}.moving.path[{q}]", f"unknown particle '{nid}'")
        i = pindex[nid]
        if nodes and (i == nodes[-1] or not np.any(pos[i] != pos[nodes[-1]])):
            ctx.fail(f"{place}.moving.path[{q}]", f"the segment from '{ids[nodes[-1]]}' to '{nid}' has zero "
                     "length (consecutive path particles must be distinct and apart)")
        nodes.append(i)
    item = {"path": nodes, "force": ctx.vec(ld["force"], f"{place}.force"),
            "speed": ctx.number(mv["speed"], f"{place}.moving.speed", positive=True),
            "start": ctx.number(mv.get("start", 0.0), f"{place}.moving.start", nonneg=True),
            "ramp": None, "schedule": None}
    _load_scaling(ctx, ld, place, item)
    return item


def _load_scaling(ctx, ld, place, item):
    """A load's `ramp` [s] or piecewise-linear `schedule` of [time, factor] pairs (not both),
    checked and stored in `item` (fixed and moving loads alike)."""
    if "ramp" in ld and "schedule" in ld:
        ctx.fail(place, "give either 'ramp' or 'schedule', not both")
    if "ramp" in ld:
        item["ramp"] = ctx.number(ld["ramp"], f"{place}.ramp", positive=True)
    if "schedule" in ld:
        sch = ctx.seq(ld["schedule"], f"{place}.schedule")
        if not sch:
            ctx.fail(f"{place}.schedule", "needs at least one [time, factor] pair")
        pts = [ctx.vec2(s, f"{place}.schedule[{q}]") for q, s in enumerate(sch)]
        for q in range(1, len(pts)):
            if pts[q][0] < pts[q - 1][0]:
                ctx.fail(f"{place}.schedule[{q}]", "times must not decrease")
        item["schedule"] = pts


def rod_prop(ctx, key, v, place):
    if key in beams.ROD_KEYS:
        return beams.rod_prop(ctx, key, v, place)
    if key == "tension_only":           # a cable: true or false (stored as 1.0 / 0.0)
        if not isinstance(v, bool):
            ctx.fail(place, f"expected true or false, got {_kind(v)}")
        return float(v)
    if key in ("EI", "buckling_k"):
        return ctx.number(v, place, positive=True)
    if key in ("yield_tension", "yield_compression"):
        return ctx.number(v, place, positive=True)
    if key == "EA":
        return ctx.number(v, place, positive=True)
    if key == "rest_length":
        return ctx.number(v, place, positive=True)
    return ctx.number(v, place, nonneg=True)


def _check_start_finite(ctx, n0, r0, total, vel, rod_mass, ea, geo, rest, gravity, pos, nodes):
    """The start's masses, strains and energies must be finite numbers (huge values overflow)."""
    part = lambda i: f"particles[{i - n0}]" if i >= n0 else f"arrays (particle 'p{i}')"
    rod = lambda j: f"rods[{j - r0}]" if j >= r0 else f"arrays (rod 'r{j}')"
    with np.errstate(all="ignore"):
        strain = (geo - rest) / rest
        g = np.asarray(gravity if gravity is not None else np.zeros(pos.shape[1]))
        limits.check_finite_totals(ctx, [
            (rod, "the rod's length", geo),
            (rod, "the rod's mass", rod_mass),
            (part, "the particle's total mass", total),
            (rod, "the rod's initial strain energy", 0.5 * ea * rest * strain ** 2),
            (part, "the particle's kinetic energy", 0.5 * total * (vel ** 2).sum(axis=1)),
            (part, "the particle's weight times its height", total * (pos @ g)),
            # the stable step and the force method's damping take sqrt(EA/L0 · m)
            (lambda j: rod(j) + ".EA", "EA/L0 times the end particles' mass",
             ea / rest * np.maximum(total[nodes[:, 0]], total[nodes[:, 1]]) if len(nodes) else ea)])


def _support(ctx, v, place):
    """Restrained components: a list like [x, y] (any of x, y, z in 3D); `pin`/true = all of them."""
    d = ctx.dim
    axes = AXES[:d]
    like = "[x, y]" if d == 2 else "[x, y, z]"
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        ctx.fail(place, f"expected a list of restrained components like {like}, got {_kind(v)}")
    if v is None or v is False or v == [] or v == "none":
        return (False,) * d
    if v is True or v in ("pin", axes):
        return (True,) * d
    if isinstance(v, str):
        if v not in axes:
            clamp = ", 'fixed' (a frame's clamp: x, y and rz)" if d == 2 else ""
            ctx.fail(place, f"expected 'pin' (every component){clamp}, 'none' or a list of restrained "
                            f"components like {like}, got '{v}'")
        v = [v]
    if not isinstance(v, list):
        ctx.fail(place, f"expected a list of restrained components like {like}, got {_kind(v)}")
    out = [False] * d
    for k, c in enumerate(v):
        if d == 2 and c == "z":
            ctx.fail(f"{place}[{k}]", "'z' is a component of a 3D scene ('dimension: 3' at the top level)")
        c = ctx.string(c, f"{place}[{k}]", tuple(axes))
        out[axes.index(c)] = True
    return tuple(out)


def _load_arrays(ctx, spec, path, material_names):
    d = ctx.dim
    empty = {"pos": np.zeros((0, d)), "rod_nodes": np.zeros((0, 2), np.int64)}
    if spec is None:
        return empty
    name = ctx.string(spec, "arrays")
    full = limits.arrays_path(ctx, name, path)          # inside the scene's folder
    z = limits.read_npz(ctx, full, name)                # sizes and dtypes from the npy headers first
    if "particle_pos" not in z:
        ctx.fail("arrays", f"'{name}' has no 'particle_pos' (N, {d}) array")

    def get(key, shape, default):
        if key not in z:
            return default
        a = z[key]
        if a.shape != shape:
            ctx.fail(f"arrays.{key}", f"expected shape {shape}, got {a.shape}")
        return limits.npz_array(ctx, key, a)

    pos = z["particle_pos"]
    if pos.ndim != 2 or pos.shape[1] != d:
        hint = "; a 3D scene needs 'dimension: 3' at the top level" if d == 2 and pos.ndim == 2 and pos.shape[1] == 3 else ""
        ctx.fail("arrays.particle_pos", f"expected shape (N, {d}), got {pos.shape}{hint}")
    n = len(pos)
    pos = get("particle_pos", (n, d), None)
    out = {"pos": pos,
           "vel": get("particle_vel", (n, d), np.zeros((n, d))),
           "mass": get("particle_mass", (n,), np.zeros(n)),
           "radius": get("particle_radius", (n,), np.zeros(n)),
           "support": get("particle_support", (n, d), np.zeros((n, d), bool))}
    if (out["mass"] < 0).any() or (out["radius"] < 0).any():
        ctx.fail("arrays", "particle_mass and particle_radius must not be negative")
    rn = z["rod_nodes"] if "rod_nodes" in z else np.zeros((0, 2), np.int64)
    if rn.ndim != 2 or rn.shape[1] != 2:
        ctx.fail("arrays.rod_nodes", f"expected (R, 2) integers, got shape {rn.shape}")
    rn = limits.npz_array(ctx, "rod_nodes", rn)
    bad = np.flatnonzero(((rn < 0) | (rn >= n)).any(axis=1))
    if len(bad):
        ctx.fail(f"arrays.rod_nodes[{bad[0]}]", f"particle index out of range 0..{n - 1}")
    out["rod_nodes"] = rn
    rm = get("rod_material", (len(rn),), np.zeros(len(rn), np.int64))
    if len(rn) and (not material_names or rm.min() < 0 or rm.max() >= len(material_names)):
        ctx.fail("arrays.rod_material", f"material index out of range (materials defined: {len(material_names)})")
    out["rod_material"] = rm
    return out
