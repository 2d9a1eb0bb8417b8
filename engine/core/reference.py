"""The same FPM time step in plain NumPy: slow, obviously correct, independent of Taichi.

Tests compare the Taichi kernels with it step by step (f64, to round-off); `fpm bench` times it
in the same run as the Taichi engine. Collisions use brute-force all pairs (`all_pairs`).
"""
from __future__ import annotations

import numpy as np


def forces(model, x, v, eps_p, t, effects, write=True):
    """Returns f (ext + elastic–plastic) [N], fd (damping) [N], rod force [N], new εp."""
    f = np.zeros_like(np.asarray(x, float))       # (N, dim): planar or spatial alike
    fd = np.zeros_like(f)
    if "gravity" in effects:
        f += model.mass[:, None] * model.gravity[None, :]
    if "loads" in effects and model.n_loads:
        np.add.at(f, model.load_node, model.load_force * model.load_factor(t)[:, None])
    if "loads" in effects and model.n_moving:
        f += model.moving_force(t)
    F = np.zeros(model.n_rods)
    new_p = eps_p.copy()
    if "rods" in effects and model.n_rods:
        i, j = model.rod_nodes[:, 0], model.rod_nodes[:, 1]
        d = x[j] - x[i]
        L = np.sqrt((d ** 2).sum(axis=1))
        e = d / L[:, None]
        eps = (L - model.rest_length) / model.rest_length
        cable = model.cables                  # tension only: no compression, no force when slack
        if "plasticity" in effects:           # paper eqs. 3–5
            el = eps - eps_p
            et = model.yield_tension / model.EA
            ec = np.where(cable, np.inf, model.yield_compression / model.EA)
            new_p = np.where(el > et, eps - et, np.where(el < -ec, eps + ec, eps_p))
        F = model.EA * (eps - new_p)          # eq. 2
        F = np.where(cable & (F < 0), 0.0, F)
        _scatter(f, i, j, F[:, None] * e)
        if "damping" in effects:              # eq. 6
            vrel = ((v[j] - v[i]) * e).sum(axis=1)
            Fd = np.where(cable & (F <= 0), 0.0, model.damping * vrel)
            _scatter(fd, i, j, Fd[:, None] * e)
    return f, fd, F, (new_p if write else eps_p)


def _scatter(out, i, j, fe):
    """out[i] += fe, out[j] −= fe (bincount: the fast NumPy scatter, ~5× np.add.at)."""
    n = len(out)
    for c in range(out.shape[1]):
        out[:, c] += np.bincount(i, fe[:, c], minlength=n) - np.bincount(j, fe[:, c], minlength=n)


def accel(model, f, fd):
    inv = np.where(model.mass > 0, 1.0 / np.where(model.mass > 0, model.mass, 1.0), 0.0)
    a = (f + fd) * inv[:, None]
    a[model.support] = 0.0
    reaction = np.where(model.support, -(f + fd), 0.0)
    return a, reaction


def step(model, state, a, dt, integrator, effects):
    """One step; returns (new state, new a, rod force, reaction). `a` is the acceleration at the
    start of the step (used by velocity Verlet)."""
    x, v, p, t = state.x.copy(), state.v.copy(), state.eps_p.copy(), state.t
    if integrator == "verlet":
        v += 0.5 * dt * a
        x += dt * v
        f, fd, F, p = forces(model, x, v, p, t + dt, effects)
        a, R = accel(model, f, fd)
        v[model.support] = 0.0
        v += 0.5 * dt * a
    else:
        f, fd, F, p = forces(model, x, v, p, t, effects)
        a, R = accel(model, f, fd)
        v[model.support] = 0.0
        if integrator == "euler":
            v += dt * a
            x += dt * v
        else:  # taylor2, eq. 1
            x += dt * v + 0.5 * dt * dt * a
            v += dt * a
    out = type(state)(x=x, v=v, eps_p=p, t=t + dt)
    return out, a, F, R


def initial_accel(model, state, effects):
    """Acceleration at the start; like the engine's first force evaluation it also applies the
    return map to a state that starts beyond yield (pre-strained rods). Returns (a, state)."""
    f, fd, _, p = forces(model, state.x, state.v, state.eps_p, state.t, effects)
    out = state.copy()
    out.eps_p = p
    return accel(model, f, fd)[0], out


def all_pairs(model, x, joined=None, margin=0.0):
    """Brute-force candidate pairs (i < j, r > 0, closer than (r_i + r_j)(1 + margin), not
    rod-joined), sorted."""
    idx = np.flatnonzero(model.radius > 0)
    if joined is None:
        joined = {tuple(sorted(map(int, e))) for e in model.rod_nodes}
    out = []
    for a in range(len(idx)):
        for b in range(a + 1, len(idx)):
            i, j = idx[a], idx[b]
            d = x[j] - x[i]
            rr = (model.radius[i] + model.radius[j]) * (1 + margin)
            if d.dot(d) < rr * rr and (min(i, j), max(i, j)) not in joined:
                out.append((int(i), int(j)))
    return sorted(out)
