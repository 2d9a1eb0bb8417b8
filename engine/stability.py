"""Stable time step and divergence diagnosis (the paper's section 4, "Common errors").

Critical time step. For a lumped-mass truss the largest eigenfrequency ω_max² of M⁻¹K is bounded
by Gershgorin's theorem applied row by row to M^{-1/2} K M^{-1/2} (`_row_bound`); it never exceeds
the simple per-node bound ω_i² ≤ 2·S_i/m_i (S_i = Σ EA/L0 at node i), i.e. dt ≤ √(2 m_i/S_i), and
is exact for a rod–mass pair. Central differences / velocity Verlet / symplectic Euler are
stable for ω·dt < 2. Damping lowers the limit to (2/ω)(√(1+ξ²) − ξ), ξ = c/(2ω), with c the
same row bound of M⁻¹C.
`dt: auto` takes SAFETY × that bound, and for collision scenes also keeps v·dt below a fraction of
the smallest radius (no tunnelling).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .result import rod_geometry

SAFETY = 0.5          # auto dt = SAFETY × the critical bound
TUNNEL_FRACTION = 0.2  # collision scenes: v_max · dt ≤ TUNNEL_FRACTION × r_min


@dataclass
class StableStep:
    dt: float          # critical bound [s] (inf when nothing limits it)
    particle: int      # index of the node that sets it (-1: none)
    rod: int           # stiffest rod at that node (-1: none)
    reason: str        # "rods" | "collisions" | "none"


def _row_bound(model, coef):
    """Gershgorin bound per free component (i, a) of M^{-1/2} A M^{-1/2}, A = Σ coef·[P, −P; −P, P]
    with P = e eᵀ: |A_ii(a,a)|/m_i + |A_ii(a,b)|·free/m_i + Σ_j (|A_ij(a,·)|·free_j)/√(m_i m_j).
    The node's own block is summed with signs first (opposite rods cancel), supported components
    are left out: for a single rod–mass pair the bound is exact. Returns (N, dim)."""
    n, dim = model.n_particles, model.x0.shape[1]
    i, j = model.rod_nodes[:, 0], model.rod_nodes[:, 1]
    d = model.x0[j] - model.x0[i]
    e = d / np.sqrt((d ** 2).sum(axis=1))[:, None]
    P = e[:, :, None] * e[:, None, :]                       # (R, dim, dim)
    free = ~model.support
    m = np.where(model.mass > 0, model.mass, np.inf)
    Kii = np.zeros((n, dim, dim))
    np.add.at(Kii, i, coef[:, None, None] * P)
    np.add.at(Kii, j, coef[:, None, None] * P)
    rows = np.zeros((n, dim))
    for a in range(dim):
        others = [b for b in range(dim) if b != a]
        own = np.abs(Kii[:, a, a])
        for b in others:
            own = own + np.abs(Kii[:, a, b]) * free[:, b]
        rows[:, a] = own / m
        for p, q in ((i, j), (j, i)):
            off = np.abs(P[:, a, a]) * free[q, a]
            for b in others:
                off = off + np.abs(P[:, a, b]) * free[q, b]
            np.add.at(rows[:, a], p, coef * off / np.sqrt(m[p] * m[q]))
    return np.where(free, rows, 0.0)


def critical_dt(model, effects=None) -> StableStep:
    """The stability bound from rods (and damping): dt ≤ (2/ω)(√(1+ξ²) − ξ) at the component with
    the largest Gershgorin bound ω² (`_row_bound`)."""
    best = StableStep(math.inf, -1, -1, "none")
    if model.n_rods == 0 or (effects is not None and "rods" not in effects):
        return best
    if getattr(model, "beams", None) is not None:      # frames: bending and rotation as well
        from .beams import critical_dt as frame_dt
        dt, i, r = frame_dt(model, effects)
        return StableStep(dt, i, r, "rods") if math.isfinite(dt) else best
    k = model.EA / model.rest_length
    with np.errstate(divide="ignore", invalid="ignore"):
        w2 = _row_bound(model, k)
        damp = model.damping if (effects is None or "damping" in effects) else np.zeros(model.n_rods)
        c = _row_bound(model, damp) if np.any(damp > 0) else np.zeros_like(w2)
        omega = np.sqrt(w2)
        # ξ = c/(2ω) in the mass-normalised form (c already divided by m)
        xi = np.where(omega > 0, c / (2.0 * omega), 0.0)
        dt = np.where(omega > 0, (2.0 / omega) * (np.sqrt(1 + xi ** 2) - xi), np.inf)
    if not np.isfinite(dt).any():
        return best
    flat = int(np.argmin(dt))
    i = flat // 2
    at_i = np.flatnonzero((model.rod_nodes == i).any(axis=1))
    r = int(at_i[np.argmax(k[at_i])]) if len(at_i) else -1
    return StableStep(float(dt.flat[flat]), i, r, "rods")


def collision_dt(model, duration) -> float:
    """v_max·dt ≤ TUNNEL_FRACTION·r_min, with v_max from the initial speeds and the fall height."""
    r = model.radius[model.radius > 0]
    if len(r) < 1:
        return math.inf
    v0 = float(np.sqrt((model.v0 ** 2).sum(axis=1)).max()) if model.n_particles else 0.0
    g = float(np.sqrt((np.asarray(model.gravity, float) ** 2).sum())) if len(model.gravity) > 2 \
        else float(np.hypot(*model.gravity))
    if model.walls and model.walls.get("box"):
        b = model.walls["box"]
        d = len(b) // 2
        h = max(b[d + k] - b[k] for k in reversed(range(d)))
    else:
        h = float(np.ptp(model.x0, axis=0).max()) if model.n_particles > 1 else 1.0
    vmax = math.sqrt(v0 ** 2 + 2 * g * h) if g > 0 else v0
    if vmax <= 0:
        return math.inf
    return TUNNEL_FRACTION * float(r.min()) / vmax


def auto_dt(model, effects, duration) -> float:
    """The `dt: auto` choice [s]."""
    bound = critical_dt(model, effects).dt * SAFETY
    if "collisions" in effects or "walls" in effects:
        bound = min(bound, collision_dt(model, duration))
    if not math.isfinite(bound):
        bound = min(1e-3, duration / 100.0)
    return float(bound)


def dt_warning(model, effects, dt, duration=1.0) -> str | None:
    """A one-line warning when a fixed dt exceeds the stable limit (or lets particles tunnel)."""
    cs = critical_dt(model, effects)
    if "collisions" in effects:
        ct = collision_dt(model, duration)
        if dt > ct / TUNNEL_FRACTION * 0.5 and dt <= cs.dt:
            return (f"dt = {dt:.3g} s lets fast particles move more than half a radius per step: they may "
                    f"pass through each other (tunnel); dt: auto would use {ct:.3g} s")
    if dt > cs.dt:
        rod = model.rod_ids[cs.rod] if cs.rod >= 0 else "?"
        return (f"dt = {dt:.3g} s exceeds the stable limit {cs.dt:.3g} s set by rod '{rod}' at "
                f"particle '{model.particle_ids[cs.particle]}' (dt: auto would use {cs.dt * SAFETY:.3g} s)")
    return None


def diagnose(model, effects, dt, integrator, state, reason, strain_bound=False) -> str:
    """Name the likely cause of a divergence (SPEC §1)."""
    cs = critical_dt(model, effects)
    parts = []
    if strain_bound and state is not None and dt <= cs.dt:
        plastic = [model.rod_ids[r] for r in np.flatnonzero(state.eps_p != 0)]
        r = int(np.argmax(np.abs(rod_geometry(model, state.x)[1])))
        if plastic:
            parts.append(f"mechanism: after rods {', '.join(plastic[:6])} yielded the structure moves "
                         f"without bound (rod '{model.rod_ids[r]}' the most stretched)")
        else:
            parts.append(f"stiffness or damping too low for the load: rod '{model.rod_ids[r]}' "
                         "is stretched beyond any elastic range")
        return f"{reason}: " + "; ".join(parts)
    if dt > cs.dt and cs.rod >= 0:
        parts.append(f"dt = {dt:.3g} s is too large for rod '{model.rod_ids[cs.rod]}' "
                     f"(stable dt ≤ {cs.dt:.3g} s; dt: auto uses {cs.dt * SAFETY:.3g} s)")
    elif integrator == "taylor2" and not np.any(model.damping > 0):
        parts.append("taylor2 gains energy on undamped rods at every dt (amplitude × √(1+(ω dt)²/2) "
                     "per step): use integrator verlet, add damping or reduce dt")
    x = state.x if state is not None else model.x0
    disp = np.sqrt(((x - model.x0) ** 2).sum(axis=1)) if np.isfinite(x).all() else None
    size = float(np.ptp(model.x0, axis=0).max()) if model.n_particles > 1 else 1.0
    if not parts and disp is not None and model.n_rods:
        strain = np.abs(rod_geometry(model, x)[1])
        run = np.flatnonzero(disp > 0.5 * size)
        if len(run):
            names = ", ".join(model.particle_ids[i] for i in run[:5])
            parts.append(f"mechanism: particles {names} run away (displacement > half the structure "
                         "size); check the supports and the yielded rods")
        elif strain.max() > 0.1:
            r = int(np.argmax(strain))
            parts.append(f"stiffness or damping too low for the load: rod '{model.rod_ids[r]}' "
                         f"reached a strain of {strain[r]:.2g}")
    if not parts:
        ct = collision_dt(model, None) if {"collisions", "walls"} & set(effects or ()) else math.inf
        if math.isfinite(cs.dt):
            parts.append(f"dt = {dt:.3g} s (stable limit {cs.dt:.3g} s); try a smaller dt")
        elif math.isfinite(ct):     # no rod bounds the step: the contacts' step does
            parts.append(f"dt = {dt:.3g} s: no rod limits the step, but particles must move at most "
                         f"{TUNNEL_FRACTION:g} of a radius a step (dt: auto would use {ct:.3g} s)")
        else:
            parts.append(f"dt = {dt:.3g} s: no rod limits the step; try a smaller dt")
    return f"{reason}: " + "; ".join(parts)
