"""Stable time step and divergence diagnosis (the paper's section 4, "Common errors").

Critical time step. For a lumped-mass truss the largest eigenfrequency is bounded (Gershgorin)
by ω_i² ≤ 2·S_i/m_i at every free node i, with S_i = Σ EA/L0 over the rods at i. Central
differences / velocity Verlet / symplectic Euler are stable for ω·dt < 2, so
    dt ≤ min_i √(2 m_i / S_i).
Damping lowers the limit to (2/ω)(√(1+ξ²) − ξ), ξ = c/(2 m ω), with the damping bound
c_i = 2·Σ C at node i (the same Gershgorin argument on the damping matrix).
`dt: auto` takes SAFETY × that bound, and for collision scenes also keeps v·dt below a fraction of
the smallest radius (no tunnelling).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SAFETY = 0.5          # auto dt = SAFETY × the critical bound
TUNNEL_FRACTION = 0.2  # collision scenes: v_max · dt ≤ TUNNEL_FRACTION × r_min


@dataclass
class StableStep:
    dt: float          # critical bound [s] (inf when nothing limits it)
    particle: int      # index of the node that sets it (-1: none)
    rod: int           # stiffest rod at that node (-1: none)
    reason: str        # "rods" | "collisions" | "none"


def critical_dt(model, effects=None) -> StableStep:
    """The stability bound from rods (and damping) at free nodes."""
    n = model.n_particles
    best = StableStep(math.inf, -1, -1, "none")
    if model.n_rods == 0 or (effects is not None and "rods" not in effects):
        return best
    k = model.EA / model.rest_length
    S = np.zeros(n)
    C = np.zeros(n)
    for e in (0, 1):
        np.add.at(S, model.rod_nodes[:, e], k)
        np.add.at(C, model.rod_nodes[:, e], model.damping if (effects is None or "damping" in effects) else 0.0)
    free = ~model.support.all(axis=1) & (S > 0)
    if not free.any():
        return best
    m = np.where(model.mass > 0, model.mass, np.inf)
    omega = np.sqrt(2.0 * S / m)
    c = 2.0 * C
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = np.where(omega > 0, c / (2.0 * m * omega), 0.0)
        dt = np.where(omega > 0, (2.0 / omega) * (np.sqrt(1 + xi ** 2) - xi), np.inf)
    dt = np.where(free, dt, np.inf)
    i = int(np.argmin(dt))
    at_i = np.flatnonzero((model.rod_nodes == i).any(axis=1))
    r = int(at_i[np.argmax(k[at_i])]) if len(at_i) else -1
    return StableStep(float(dt[i]), i, r, "rods")


def collision_dt(model, duration) -> float:
    """v_max·dt ≤ TUNNEL_FRACTION·r_min, with v_max from the initial speeds and the fall height."""
    r = model.radius[model.radius > 0]
    if len(r) < 1:
        return math.inf
    v0 = float(np.sqrt((model.v0 ** 2).sum(axis=1)).max()) if model.n_particles else 0.0
    g = float(np.hypot(*model.gravity))
    if model.walls and model.walls.get("box"):
        b = model.walls["box"]
        h = max(b[3] - b[1], b[2] - b[0])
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


def dt_warning(model, effects, dt) -> str | None:
    """A one-line warning when a fixed dt exceeds the stable limit, else None."""
    cs = critical_dt(model, effects)
    if dt > cs.dt:
        rod = model.rod_ids[cs.rod] if cs.rod >= 0 else "?"
        return (f"dt = {dt:.3g} s exceeds the stable limit {cs.dt:.3g} s set by rod '{rod}' at "
                f"particle '{model.particle_ids[cs.particle]}' (dt: auto would use {cs.dt * SAFETY:.3g} s)")
    return None


def diagnose(model, effects, dt, integrator, state, reason) -> str:
    """Name the likely cause of a divergence (SPEC §1)."""
    cs = critical_dt(model, effects)
    parts = []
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
        L = np.sqrt(((x[model.rod_nodes[:, 1]] - x[model.rod_nodes[:, 0]]) ** 2).sum(axis=1))
        strain = np.abs(L - model.rest_length) / model.rest_length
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
        parts.append(f"dt = {dt:.3g} s (stable limit {cs.dt:.3g} s); try a smaller dt")
    return f"{reason}: " + "; ".join(parts)
