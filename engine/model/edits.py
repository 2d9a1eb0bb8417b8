"""The window's edits as Model → Model functions: no Taichi, no simulation.

Each edit reads the model's tables (engine/model/builder.py), changes rows, and builds the new
model with the one builder, so it gives the model the loader gives for the scene with that edit
(masses lumped, compression limits capped, schedules and paths laid out as `build_model` does).
The model passed in is left as it is: undo is keeping it. An edit that cannot be applied raises
`EditError` (one line for the user) and changes nothing. `Session` (engine/session/commands.py)
carries the state along, keeps undo/redo, and hands the new model to the simulation.
"""
from __future__ import annotations

import math

import numpy as np

from engine.model.beams import RELEASE, frame_problems
from engine.model.builder import rod_lengths
from engine.model.model import Model
from engine.model.scene import Ctx, SceneError, rod_prop

ROD_KEYS = ("EA", "yield_tension", "yield_compression", "damping")
BEAM_KEYS = ("EI", "release", "plastic_moment")        # a beam's, besides ROD_KEYS (docs/frames.md)
ROD_KINDS = ("bar", "beam")     # what `add_rod` adds: axial only (the scene's `type: rod`) or bending
PARTICLE_KEYS = ("mass", "radius", "support_x", "support_y", "support_z", "support_rz")
DAMPING_RATIO = 0.25   # a first rod's damping: this fraction of the rod–mass pair's critical
                       # damping 2√(k m), about what the lecture scenes use (hyperstatic square ≈ 0.25)
SLENDERNESS = 20.0     # a first beam's L0/r (r = √(EI/EA), its radius of gyration): a stocky member
                       # whose transverse stiffness 12EI/L0³ is 12/20² = 3% of its axial EA/L0
STEEL_RHO_OVER_E = 7850.0 / 2.1e11   # [s²/m²] a beam with no mass to copy is steel: its mass per
                       # length ρA = (ρ/E)·EA, so that it has the rotational inertia a turning end needs


class EditError(ValueError):
    """An edit that cannot be applied (shown to the user, nothing changed)."""


# -- particles ------------------------------------------------------------------------------------
def add_particle(model: Model, pos, mass=1.0, pid=None) -> Model:
    """A free particle at `pos` [m] with own mass `mass` [kg], id `pid` (default `fresh_id`)."""
    t = model.tables()
    pid = pid or fresh_id(model.particle_ids, "N")
    if pid in model.particle_ids:
        raise EditError(f"a particle '{pid}' is already there")
    pos = np.asarray(pos, float).reshape(model.dim)
    if not float(mass) > 0:
        raise EditError(f"particle '{pid}' would have no mass and not be fully supported")
    return Model.from_tables(t.with_changes(particles=t.particles.append(ids=pid, x0=pos, own_mass=float(mass))))


def delete_particle(model: Model, i: int) -> Model:
    """Particle i and the rods, loads and moving loads on it."""
    keep = np.arange(model.n_particles) != i
    new = Model.from_tables(model.tables().keep_particles(keep))
    return _checked(new, f"deleting '{model.particle_ids[i]}'")


def set_particle(model: Model, i: int, key: str, value) -> Model:
    """Particle i's own `mass` [kg] (masses lumped again), `radius` [m] (both at least 0) or
    `support_x`/`support_y`/`support_z` (bool); `support_rz` (bool, 2D): its rotation held."""
    t = model.tables()
    if key == "mass":
        p = t.particles.set("own_mass", i, max(float(value), 0.0))
    elif key == "radius":
        p = t.particles.set("radius", i, max(float(value), 0.0))
    elif key == "support_rz":
        return set_support(model, i, list(model.support[i]) + [bool(value)])
    elif key in PARTICLE_KEYS[2:2 + model.dim]:
        row = model.support[i].copy()
        row["xyz".index(key[-1])] = bool(value)
        p = t.particles.set("support", i, row)
    else:
        raise EditError(f"unknown particle property '{key}'")
    new = Model.from_tables(t.with_changes(particles=p))
    if new.mass[i] <= 0 and not new.support[i].all():
        raise EditError(f"particle '{model.particle_ids[i]}' would have no mass and not be fully supported")
    return new


def set_support(model: Model, i: int, restrained) -> Model:
    """Restrain (True) or free each component of particle i: dim of them, or in 2D three,
    [x, y, rz] (rz: its rotation held, the scene's `support: [x, y, rz]`; a truss given an rz
    becomes a frame, as its scene would)."""
    t = model.tables()
    row = np.asarray(restrained, bool).reshape(-1)
    if len(row) not in (model.dim, 3 if model.dim == 2 else model.dim):
        raise EditError(f"a support has {model.dim} components" + (" (or x, y, rz)" if model.dim == 2 else ""))
    if model.mass[i] <= 0 and not row[:model.dim].all():
        raise EditError(f"particle '{model.particle_ids[i]}' has no mass: it must stay fully supported")
    p = t.particles.set("support", i, row[:model.dim])
    if len(row) > model.dim:
        p = p.set("rz", i, bool(row[model.dim]))
    return _checked(Model.from_tables(t.with_changes(particles=p)), f"supporting '{model.particle_ids[i]}'")


# -- rods -----------------------------------------------------------------------------------------
def rod_between(model: Model, i: int, j: int):
    """Index of the rod joining particles i and j (either way round), else None."""
    n = model.rod_nodes
    hit = np.flatnonzero(((n[:, 0] == i) & (n[:, 1] == j)) | ((n[:, 0] == j) & (n[:, 1] == i)))
    return int(hit[0]) if len(hit) else None


def add_rod(model: Model, i: int, j: int, EA=None, rid=None, x=None, kind="bar", **props) -> Model:
    """A rod from particle i to j, its rest length their distance at positions `x` (default the
    reference positions x0; the loader's rule, `rod_lengths`). `kind` (ROD_KINDS): a "bar"
    (axial only) or a "beam" (it bends: docs/frames.md; the first beam makes a truss a frame,
    as a scene with one beam is). Not given: EA the median of the rods' (1e7 N for a first
    rod), mass per length the median (a beam's: the beams', else the rods', else steel's for its
    EA, STEEL_RHO_OVER_E), damping the median (a first rod: DAMPING_RATIO of its critical
    damping), no yield limits; a beam's EI the beams' median (a first beam: EA·(L0/SLENDERNESS)²),
    no release, no plastic moment. `props`: yield_tension, yield_compression, damping,
    mass_per_length; a beam's EI, release (its released ends: "start", "end"), plastic_moment —
    each checked by the loader's rule."""
    m = model
    if i == j:
        raise EditError("a rod needs two different particles")
    dup = rod_between(m, i, j)
    if dup is not None:
        raise EditError(f"no rod added: {m.rod_ids[dup]} already joins {m.particle_ids[i]} and {m.particle_ids[j]}")
    if kind not in ROD_KINDS:
        raise EditError(f"a rod is a {' or a '.join(ROD_KINDS)}, not '{kind}'")
    beam = kind == "beam"
    unknown = set(props) - set(ROD_KEYS + ("mass_per_length",) + (BEAM_KEYS if beam else ()))
    if unknown:
        key = sorted(unknown)[0]
        raise EditError(f"'{key}' is a beam's: add the rod as a beam" if key in BEAM_KEYS
                        else f"unknown rod property '{key}'")
    x = m.x0 if x is None else np.asarray(x, float)
    L0 = float(rod_lengths(x, np.array([[i, j]]))[0])
    if L0 <= 0:
        raise EditError("the two particles are at the same place")
    rid = rid or fresh_id(m.rod_ids, "R")
    if rid in m.rod_ids:
        raise EditError(f"a rod '{rid}' is already there")
    value = lambda key: loader_rule(key, props[key], f"rod {rid}: {key}")
    EA_new = float(EA or (np.median(m.EA) if m.n_rods else 1e7))
    beams_now = m.beams.is_beam if m.beams is not None else np.zeros(m.n_rods, bool)
    like = beams_now if beam and beams_now.any() else np.ones(m.n_rods, bool)   # the rods it copies
    if "mass_per_length" in props:
        mpl = float(value("mass_per_length"))
    else:
        mpl = float(np.median(m.rod_mass[like] / m.rest_length[like])) if like.any() else 0.0
        if beam and not mpl > 0:
            mpl = STEEL_RHO_OVER_E * EA_new
    if m.n_rods:
        damping = float(np.median(m.damping))
    else:   # the first rod: damped like a lecture scene, so a first triangle settles
        m_end = 0.5 * (m.mass[i] + m.mass[j]) + 0.5 * mpl * L0
        damping = DAMPING_RATIO * 2.0 * math.sqrt(EA_new / L0 * max(m_end, 1e-9))
    t = m.tables()
    row = dict(ids=rid, nodes=[i, j], rest_length=L0, EA=EA_new, mass=mpl * L0,
               damping=float(value("damping")) if "damping" in props else damping)
    for key in ("yield_tension", "yield_compression", "plastic_moment"):
        if key in props:
            row[key] = float(value(key))
    if beam:
        if "EI" in props:
            row["EI"] = float(value("EI"))
        else:
            row["EI"] = (float(np.median(m.beams.EI[beams_now])) if beams_now.any()
                         else EA_new * (L0 / SLENDERNESS) ** 2)
        ends = props.get("release", ())
        ends = [ends] if isinstance(ends, str) else list(ends)
        if any(e not in RELEASE for e in ends):
            raise EditError(f"rod {rid}: release: the released ends are 'start' and 'end'")
        row.update(is_beam=True, release=[e in ends for e in RELEASE])
    new = Model.from_tables(t.with_changes(rods=t.rods.append(**row)))
    return _checked(new, f"adding '{rid}'")


def delete_rod(model: Model, r: int) -> Model:
    """Rod r (its events with it); its mass share leaves its end particles (a beam's rotational
    inertia too; the last beam of a frame without rz or moments leaves a truss, as its scene)."""
    new = Model.from_tables(model.tables().keep_rods(np.arange(model.n_rods) != r))
    return _checked(new, f"deleting '{model.rod_ids[r]}'")


def set_rod(model: Model, r: int, key: str, value) -> Model:
    """Rod r's `key` (ROD_KEYS; a beam's also EI [N m²] and plastic_moment [N m]) to `value`,
    checked by the loader's rule for that key (engine/model/scene.py: EA, EI, yield forces and
    plastic moment positive, damping not negative); a yield force or plastic moment of inf is no
    limit, as the key left out. The compression limit stays capped by the Euler load."""
    beam = model.beams is not None and bool(model.beams.is_beam[r])
    if key not in ROD_KEYS + (("EI", "plastic_moment") if beam else ()):
        raise EditError(f"'{key}' is a beam's: rod {model.rod_ids[r]} is not a beam" if key in BEAM_KEYS
                        else f"unknown rod property '{key}'")
    value = float(value)
    if not ((key.startswith("yield") or key == "plastic_moment") and value == math.inf):
        value = loader_rule(key, value, f"rod {model.rod_ids[r]}: {key}")
    t = model.tables()
    return Model.from_tables(t.with_changes(rods=t.rods.set(key, r, value)))


# -- loads ----------------------------------------------------------------------------------------
def add_load(model: Model, i: int, force) -> Model:
    """A constant nodal load `force` [N] (dim components) on particle i."""
    t = model.tables()
    return Model.from_tables(t.with_changes(loads=t.loads.append(
        node=i, force=np.asarray(force, float).reshape(model.dim))))


def remove_load(model: Model, k: int) -> Model:
    """Nodal load k (its schedule rows with it)."""
    t = model.tables()
    return Model.from_tables(t.with_changes(loads=t.loads.without(k)))


def set_load_forces(model: Model, forces) -> Model:
    """Every nodal load's force [N] to the rows of `forces` (L, dim)."""
    t = model.tables()
    F = np.asarray(forces, float).reshape(model.n_loads, model.dim)
    return Model.from_tables(t.with_changes(loads=t.loads.replace(force=F)))


def add_moving_load(model: Model, path, force, speed, start=0.0, ramp=0.0) -> Model:
    """A load `force` [N] travelling along the particles `path` (indices, at least two, no
    zero-length segment) at `speed` [m/s] from time `start` [s] (docs/scene-format.md)."""
    m = model
    nodes = []
    for p in path:
        p = int(p)
        if not 0 <= p < m.n_particles:
            raise EditError(f"no particle {p}")
        if nodes and (p == nodes[-1] or not np.any(m.x0[p] != m.x0[nodes[-1]])):
            raise EditError(f"the path's segment from '{m.particle_ids[nodes[-1]]}' to "
                            f"'{m.particle_ids[p]}' has zero length")
        nodes.append(p)
    if len(nodes) < 2:
        raise EditError("a moving load needs a path of at least two particles")
    speed = float(speed)
    if not (math.isfinite(speed) and speed > 0):
        raise EditError("the speed must be a positive number [m/s]")
    force = np.asarray(force, float).reshape(m.dim)
    if not np.isfinite(force).all():
        raise EditError("the force must be finite")
    t = m.tables()
    return Model.from_tables(t.with_changes(moving=t.moving.append(
        force=force, speed=speed, start=float(start), ramp=float(ramp), path=np.array(nodes, np.int32))))


def deck_path(model: Model) -> list:
    """A path for "drive a load across": the structure's lowest particles (within 1% of its
    size of the lowest one), left to right, as indices; [] when fewer than two."""
    if model.n_particles < 2:
        return []
    x = model.x0
    size = float(np.ptp(x, axis=0).max()) or 1.0
    low = np.flatnonzero(x[:, 1] <= x[:, 1].min() + 0.01 * size)
    low = low[np.argsort(x[low, 0], kind="stable")]
    return [int(i) for i in low] if len(low) >= 2 else []


# -- shared ---------------------------------------------------------------------------------------
def loader_rule(key, value, place):
    """`value` checked as the scene loader checks rod property `key` (engine/model/scene.py), or
    EditError with the loader's words."""
    try:
        return rod_prop(Ctx(None), key, value, place)
    except SceneError as e:
        raise EditError(str(e).removeprefix("<scene>: ")) from None


def fresh_id(ids, prefix):
    """The id the next add gives: prefix + the first free number from len(ids) + 1 ("N4")."""
    taken = set(ids)
    k = len(ids) + 1
    while f"{prefix}{k}" in taken:
        k += 1
    return f"{prefix}{k}"


def _checked(new: Model, what: str) -> Model:
    """`new`, unless a particle in it has no mass and is not fully supported (it could not move),
    or it is a frame the loader would refuse (engine/model/beams.py `frame_problems`: a moment
    acting on nothing, a turning particle without rotational inertia)."""
    bad = np.flatnonzero((new.mass <= 0) & ~new.support.all(axis=1))
    if len(bad):
        raise EditError(f"{what} would leave particle '{new.particle_ids[bad[0]]}' without mass; "
                        "give it a mass or a support first")
    b = new.beams
    if b is not None:
        for _kind, _k, text in frame_problems(new.particle_ids, new.rod_nodes, b.is_beam, b.release,
                                              b.rz, b.inertia, new.load_node, b.load_moment):
            raise EditError(f"{what}: {text}")
    return new
