"""Direct-stiffness solution of a truss: the exact small-displacement linear answer.

K = Σ_rods (EA/L0) · [e eᵀ, −e eᵀ; −e eᵀ, e eᵀ] with e the rod's unit vector in the initial
geometry; K_ff u_f = F_f on the free components; N = (EA/L0) e·(u_j − u_i); reactions
R = K u − F on the restrained components. A singular K_ff is a mechanism.
"""
from __future__ import annotations

import numpy as np

from engine.analysis.stiffness_sparse import Mechanism  # noqa: F401  (statics.Mechanism: one class, raised by both solvers)
from engine.analysis.stiffness_sparse import solve as solve_sparse


DENSE_MAX = 3000   # particles: the dense solver's limit (a 6000² matrix is 288 MB); above it
                   # `solve` uses stiffness_sparse.solve


def _length(d):
    """|d| of one rod's vector (2 or 3 components); np.hypot, so 2D is bit for bit as before."""
    return np.hypot(*d) if len(d) == 2 else np.hypot(np.hypot(d[0], d[1]), d[2])


def stiffness(model, rods=None, EA=None):
    """(dN, dN) global stiffness of the given rods (default: all); d = 2 or 3."""
    n, D = model.x0.shape
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods)
    EA = model.EA if EA is None else EA
    K = np.zeros((D * n, D * n))
    for r in rods:
        i, j = model.rod_nodes[r]
        d = model.x0[j] - model.x0[i]
        L = _length(d)
        e = d / L
        k = EA[r] / model.rest_length[r] * np.outer(e, e)
        # a rod whose rest length differs from its initial length is pre-strained; the linear
        # solution treats the initial force as a load (below)
        for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
            K[D * a:D * a + D, D * b:D * b + D] += s * k
    return K


def solve(model, F=None, rods=None, support=None, EA=None):
    """Linear static solution. F: (N, d) nodal loads [N] (default: full loads + gravity).
    Returns dict u (N, d) [m], N (R,) rod forces [N] (0 for rods not in `rods`), reaction (N, d)."""
    n, D = model.x0.shape
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods, int)
    support = model.support if support is None else support
    EA = model.EA if EA is None else EA
    F = model.external_force(np.inf) if F is None else np.asarray(F, float)
    if n > DENSE_MAX:                      # beyond the dense limit: the same solve on sparse matrices
        return solve_sparse(model, F, rods, support, EA)
    K = stiffness(model, rods, EA)
    # initial (pre-strain) forces of rods whose rest length differs from the initial distance
    N0 = np.zeros(model.n_rods)
    f0 = np.zeros((n, D))
    for r in rods:
        i, j = model.rod_nodes[r]
        d = model.x0[j] - model.x0[i]
        L = _length(d)
        N0[r] = EA[r] * (L - model.rest_length[r]) / model.rest_length[r]
        f0[i] += N0[r] * d / L
        f0[j] -= N0[r] * d / L
    rhs = (F + f0).reshape(-1)
    free = ~support.reshape(-1)
    u = np.zeros(D * n)
    Kff = K[np.ix_(free, free)]
    if free.any():
        w, V = np.linalg.eigh(Kff)
        scale = max(np.abs(w).max(), 1e-300)
        if w.min() <= 1e-10 * scale:
            mode = np.zeros(D * n)
            mode[free] = V[:, 0]
            raise Mechanism("the structure is a mechanism (it can move without straining a rod)", mode)
        u[free] = np.linalg.solve(Kff, rhs[free])
    Ku = K @ u
    reaction = (Ku - rhs).reshape(n, D)
    reaction[~support] = 0.0
    U = u.reshape(n, D)
    Nf = np.zeros(model.n_rods)
    for r in rods:
        i, j = model.rod_nodes[r]
        d = model.x0[j] - model.x0[i]
        e = d / _length(d)
        Nf[r] = N0[r] + EA[r] / model.rest_length[r] * e.dot(U[j] - U[i])
    return {"u": U, "N": Nf, "reaction": reaction}


def describe_mode(model, mode, support=None):
    """A few words on a mechanism mode: which particles move, and a rigid rotation if it is one."""
    n, D = model.x0.shape
    m = mode.reshape(n, D)
    amp = np.hypot(m[:, 0], m[:, 1]) if D == 2 else np.linalg.norm(m, axis=1)
    moving = [model.particle_ids[i] for i in np.flatnonzero(amp > 0.05 * amp.max())]
    # rigid rotation about a particle p: m_i ≈ ω × (x_i − x_p) (in the plane; the 3D words
    # come from check.py)
    for p in range(n if D == 2 else 0):
        if amp[p] < 1e-9 * amp.max():
            rel = model.x0 - model.x0[p]
            rot = np.stack([-rel[:, 1], rel[:, 0]], axis=1)
            w = (rot * m).sum() / max((rot * rot).sum(), 1e-300)
            if np.abs(m - w * rot).max() < 1e-6 * amp.max():
                return f"free to rotate about {model.particle_ids[p]}"
    if np.abs(m - m.mean(axis=0)).max() < 1e-6 * amp.max():
        return "free to translate"
    verb = "moves" if len(moving) == 1 else "move"
    return "free to move (" + ", ".join(moving[:6]) + f" {verb} without straining a rod)"
