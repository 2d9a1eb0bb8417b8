"""Frames, the model side: the scene keys of beams (`type: beam`, `release`, `plastic_moment`,
rotational supports `rz`, `moment` loads, particle `inertia`), their checks, and the arrays the
engine, the frame solve and the results read (`Beams`). The rules stated in docs/frames.md live
here, once:

  rotational inertia  J_i = own `inertia` + Σ over the beams at i of m_b·L0²/24 (each end takes
                      the half of the beam next to it, a rod of mass m_b/2 and length L0/2
                      turning about its end: (m_b/2)(L0/2)²/3)
  bending damping     a beam's dashpot C [N s/m] acts on the transverse motion of its ends as on
                      the axial one: the bending dashpot is the bending law with EI/L0 replaced
                      by C·L0²/12, M_d = (C·L0²/12)(4β̇_a + 2β̇_b) at the start and
                      (C·L0²/12)(2β̇_a + 4β̇_b) at the end (β̇ the end rotation rates relative
                      to the chord; a released end as the law, 3β̇). So a transverse relative
                      velocity w of the ends meets the force C·w (12EI/L0³ → C), as the axial
                      one does (EA/L0 → C)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROD_KEYS = ("type", "release", "plastic_moment")     # beam keys on a rod (release: rods only)
ROD_TYPES = ("rod", "beam")
RELEASE = {"start": 1, "end": 2}
ENDS = ("start", "end")                             # a rod's ends, in the order of its `nodes`


# -- scene keys (called by engine/model/scene.py with its error context) ----------------------------
def rod_prop(ctx, key, v, place):
    """A beam key read into the loader's numeric table: type → 1.0 (beam) / 0.0 (rod);
    release → bit mask (1 start, 2 end); plastic_moment → Mp [N m]."""
    if key == "type":
        return float(ctx.string(v, place, ROD_TYPES) == "beam")
    if key == "release":
        ends = [v] if isinstance(v, str) else v
        if not isinstance(ends, list) or not ends:
            ctx.fail(place, "expected a list of released ends: [start], [end] or [start, end]")
        mask = 0
        for k, e in enumerate(ends):
            mask |= RELEASE[ctx.string(e, f"{place}[{k}]", tuple(RELEASE))]
        return float(mask)
    return ctx.number(v, place, positive=True)


def rod_arrays(ctx, props, rod_ids, r0):
    """(is_beam (R,) bool, release (R, 2) bool, plastic_moment (R,) [N m], inf = elastic), with
    the checks: a beam needs EI; release and plastic_moment belong to beams; beams are planar."""
    is_beam = np.nan_to_num(props["type"], nan=0.0) > 0
    mask = np.nan_to_num(props["release"], nan=0.0).astype(int)
    mp = props["plastic_moment"]
    place = lambda j: f"rods[{j - r0}]" if j >= r0 else f"arrays (rod '{rod_ids[j]}')"
    for j in np.flatnonzero(is_beam):
        if ctx.dim != 2:
            ctx.fail(f"{place(j)}.type", "beams are planar: a scene with beams needs dimension: 2")
        if not np.isfinite(props["EI"][j]):
            ctx.fail(f"{place(j)}.EI", f"beam '{rod_ids[j]}' needs a bending stiffness EI [N m²]")
    for key, bad in (("release", mask > 0), ("plastic_moment", np.isfinite(mp))):
        for j in np.flatnonzero(bad & ~is_beam):
            ctx.fail(f"{place(j)}.{key}", f"rod '{rod_ids[j]}' is not a beam (give it type: beam)")
    release = np.stack([(mask & 1) > 0, (mask & 2) > 0], axis=1).reshape(-1, 2)
    return is_beam, release, np.where(np.isfinite(mp), mp, np.inf)


def take_rz(ctx, v, place):
    """A support list without its `rz` (2D: the rotation), and whether it had one. `fixed` is
    [x, y, rz]."""
    if v == "fixed":
        v = ["x", "y", "rz"]
    if isinstance(v, list) and "rz" in v:
        if ctx.dim != 2:
            ctx.fail(place, "'rz' is a rotational support of a planar (dimension: 2) frame")
        return [c for c in v if c != "rz"], True
    return v, False


def scene_arrays(ctx, p, r, loads, n0):
    """The scene's beam data (a dict), or None for a scene without beams, rz or moments.
    Checks that a moment load and a turning particle have something to act on."""
    is_beam, release, mp = r["beam"]
    rz, inertia = p["rz"], p["inertia"]
    moments = np.array([ld.get("moment", 0.0) for ld in loads], float)
    if not is_beam.any() and not rz.any() and not np.any(moments) and not np.any(inertia):
        return None
    n = len(p["ids"])
    J = lumped_inertia(n, inertia, r["nodes"], is_beam, r["mass"], r["rest"])
    place = lambda i: f"particles[{i - n0}]" if i >= n0 else f"arrays (particle '{p['ids'][i]}')"
    node = np.array([ld["node"] for ld in loads], int)
    for kind, k, text in frame_problems(p["ids"], r["nodes"], is_beam, release, rz, J, node, moments):
        ctx.fail(f"loads[{k}].moment" if kind == "load" else place(k), text)
    return {"is_beam": is_beam, "release": release, "plastic_moment": mp, "rz": rz,
            "inertia": inertia, "load_moment": moments}


def frame_problems(ids, rod_nodes, is_beam, release, rz, inertia, load_node, load_moment):
    """What a frame must not have, in the loader's order (the loader and the window's edits,
    engine/model/edits.py, both refuse it): ("load", k, text) for a moment load on a particle
    that no beam end is rigidly joined to, ("particle", i, text) for a particle that turns but
    has no rotational inertia J (lumped, `inertia`) and no rz support."""
    rot = rotation_dof(len(ids), rod_nodes, is_beam, release)
    for k in np.flatnonzero((np.asarray(load_moment) != 0) & ~rot[np.asarray(load_node, int)]):
        yield ("load", int(k), f"particle '{ids[load_node[k]]}' has no beam end rigidly joined to it: "
               "a moment there acts on nothing")
    for i in np.flatnonzero(rot & ~rz & ~(inertia > 0)):
        yield ("particle", int(i), f"particle '{ids[i]}' turns with its beams but has no rotational "
               "inertia (give it 'inertia' [kg m²] or its beams 'mass_per_length')")


# -- the rules ------------------------------------------------------------------------------
def rotation_dof(n, rod_nodes, is_beam, release):
    """(N,) bool: particles that turn (a beam end is rigidly joined to them)."""
    rot = np.zeros(n, bool)
    for e in (0, 1):
        sel = is_beam & ~release[:, e]
        rot[rod_nodes[sel, e]] = True
    return rot


def end_index(model, r, name):
    """0 or 1: the end of rod r named `start`, `end` or by the id of its end particle; None for
    any other name (and for a particle id on a rod whose two ends are that particle)."""
    if name in ENDS:
        return ENDS.index(name)
    ids = [model.particle_ids[i] for i in model.rod_nodes[r]]
    return ids.index(name) if name in ids and ids[0] != ids[1] else None


def released_end_slope(beta_other, moment, k):
    """A released end's rotation relative to the chord [rad], from the beam's law with that
    end's moment M known (zero at a hinge; the force method's unit pair across one, otherwise):
    M = k(4β + 2β_other), k = EI/L0, gives β = M/(4k) − β_other/2."""
    return moment / (4.0 * k) - 0.5 * beta_other


def lumped_inertia(n, own, rod_nodes, is_beam, rod_mass, rest_length):
    """(N,) rotational inertia [kg m²]: own + Σ m_b L0²/24 over the beams at the particle."""
    J = np.array(own, float, copy=True)
    share = np.where(is_beam, rod_mass * rest_length ** 2 / 24.0, 0.0)
    for e in (0, 1):
        np.add.at(J, rod_nodes[:, e], share)
    return J


def end_rotations(x0, x, theta, rod_nodes):
    """(K, 2) each rod's end rotations relative to its chord, β = θ − ψ wrapped to (−π, π] [rad],
    at positions x [m] and particle rotations θ [rad]; ψ is the chord's turn from its direction
    at x0 (the kernels' rule, engine/core/kernels/beams.py `eval_beam`)."""
    rod_nodes = np.asarray(rod_nodes, int).reshape(-1, 2)
    d0 = x0[rod_nodes[:, 1]] - x0[rod_nodes[:, 0]]
    d = x[rod_nodes[:, 1]] - x[rod_nodes[:, 0]]
    psi = np.arctan2(d0[:, 0] * d[:, 1] - d0[:, 1] * d[:, 0], (d0 * d).sum(axis=1))
    beta = np.asarray(theta, float)[rod_nodes] - psi[:, None]
    return np.arctan2(np.sin(beta), np.cos(beta))


def bending_dashpot(damping, rest_length):
    """(R,) C·L0²/12 [N m s]: what EI/L0 is to the bending law, this is to its dashpot."""
    return damping * rest_length ** 2 / 12.0


def hinges(beams, moment):
    """(R, 2) bool: beam ends on their plastic moment, |M| ≥ (1 − 1e-6)·Mp (the rods' rule)."""
    mp = beams.plastic_moment[:, None]
    return beams.is_beam[:, None] & np.isfinite(mp) & (np.abs(moment) >= (1 - 1e-6) * mp)


def plastic_names(model):
    """What can yield, in the collapse watch's order: the rods, then each beam's two ends
    ('AB at A')."""
    names = list(model.rod_ids)
    if model.beams is not None:
        for r, rid in enumerate(model.rod_ids):
            for e in (0, 1):
                names.append(f"{rid} at {model.particle_ids[model.rod_nodes[r, e]]}")
    return names


@dataclass
class Beams:
    """The frame part of a model (None on a model without beams). R rods, N particles, L loads."""
    is_beam: np.ndarray        # (R,) bool, the rod bends
    EI: np.ndarray             # (R,) bending stiffness [N m²] (0 for a rod that does not bend)
    release: np.ndarray        # (R, 2) bool, end moment held at zero (a hinge) at start / end
    plastic_moment: np.ndarray  # (R,) Mp [N m], inf = elastic
    rz: np.ndarray             # (N,) bool, rotation restrained
    own_inertia: np.ndarray    # (N,) the particle's own rotational inertia [kg m²]
    inertia: np.ndarray        # (N,) lumped rotational inertia J [kg m²] (rule above)
    load_moment: np.ndarray    # (L,) the moment of each nodal load [N m], counter-clockwise

    @property
    def index(self) -> np.ndarray:
        """Indices of the beams among the rods."""
        return np.flatnonzero(self.is_beam)

    @property
    def has_plasticity(self) -> bool:
        return bool(np.isfinite(self.plastic_moment[self.is_beam]).any())

    def rotation_dof(self, model) -> np.ndarray:
        return rotation_dof(model.n_particles, model.rod_nodes, self.is_beam, self.release)

    def external_moment(self, model, t) -> np.ndarray:
        """(N,) nodal moments at time t [N m] (the loads' ramps and schedules apply)."""
        M = np.zeros(model.n_particles)
        if model.n_loads:
            np.add.at(M, model.load_node, self.load_moment * model.load_factor(t))
        return M


# -- results ----------------------------------------------------------------------------------
def add_results(res, model, state, derived):
    """A frame's entries in the result file: each beam's `moment` [M_start, M_end] (counter-
    clockwise on its ends) [N m], `shear` (M_start + M_end)/L [N] and `hinge` [bool, bool]; each
    particle's `rotation` [rad]; the reaction's third component (the moment) where rz is
    supported."""
    f = lambda v: float(v) + 0.0
    b = model.beams
    theta = state.rot["theta"] if state.rot is not None else np.zeros(model.n_particles)
    for i, pid in enumerate(model.particle_ids):
        p = res["particles"][pid]
        p["rotation"] = f(theta[i])
        if b.rz[i]:
            p["reaction"] = p["reaction"] + [f(derived["reaction_moment"][i])]
    for r in np.flatnonzero(b.is_beam):
        e = res["rods"][model.rod_ids[r]]
        e["moment"] = [f(derived["moment"][r, 0]), f(derived["moment"][r, 1])]
        e["shear"] = f(derived["shear"][r])
        e["hinge"] = [bool(derived["hinge"][r, 0]), bool(derived["hinge"][r, 1])]
