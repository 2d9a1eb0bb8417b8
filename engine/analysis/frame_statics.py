"""Direct-stiffness solution of a plane frame: the exact small-displacement linear answer, with
three degrees of freedom (ux, uy, θ) per node (see docs/frames.md).

Each beam contributes the Euler–Bernoulli element stiffness in its local axes (u1, v1, θ1, u2,
v2, θ2), with EA/L, 12EI/L³, 6EI/L², 4EI/L, 2EI/L; a released end's rotation is condensed out
(static condensation: the end moment is zero and that rotation belongs to no node). Truss rods
(axial only) contribute EA/L on the translations. A node's rotation is a degree of freedom only
where at least one beam end is rigidly connected to it; otherwise it is not in the system.
K_ff u_f = F_f on the free components; reactions R = K u − F on the restrained ones (the third
component a moment where `rz` is supported). A singular K_ff is a mechanism.

End forces are those the nodes exert on the beam, in the beam's local axes: M_a, M_b
counter-clockwise, the shear (M_a + M_b)/L across the chord, the axial force tension positive.
Pure NumPy: the engine's frames are checked against this.
"""
from __future__ import annotations

import numpy as np

from engine.model.beams import bending_dashpot
from engine.analysis.stiffness_sparse import Mechanism


def element_stiffness(L, EA, EI, release=(False, False)):
    """(6, 6) local stiffness of a beam (u1, v1, θ1, u2, v2, θ2), with released end rotations
    condensed out (their rows and columns are zero). EI = 0 (or not finite): a truss rod."""
    a = EA / L
    k = np.zeros((6, 6))
    k[0, 0] = k[3, 3] = a
    k[0, 3] = k[3, 0] = -a
    if not (np.isfinite(EI) and EI > 0):
        return k
    b = EI / L ** 3
    kb = b * np.array([[12, 6 * L, -12, 6 * L],
                       [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                       [-12, -6 * L, 12, -6 * L],
                       [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    rel = [q for q, r in zip((1, 3), release) if r]         # rows of θ1, θ2 in kb
    keep = [q for q in range(4) if q not in rel]
    if rel:
        kc = kb[np.ix_(keep, keep)] - kb[np.ix_(keep, rel)] @ np.linalg.solve(
            kb[np.ix_(rel, rel)], kb[np.ix_(rel, keep)])
        kb = np.zeros((4, 4))
        kb[np.ix_(keep, keep)] = kc
    idx = [1, 2, 4, 5]
    k[np.ix_(idx, idx)] += kb
    return k


def rotation_matrix(c, s):
    """(6, 6) global → local for a beam with direction (c, s)."""
    T = np.zeros((6, 6))
    for o in (0, 3):
        T[o:o + 3, o:o + 3] = [[c, s, 0], [-s, c, 0], [0, 0, 1]]
    return T


def rotation_dofs(n, rod_nodes, is_beam, release):
    """(N,) bool: the nodes whose rotation is a degree of freedom (a rigid beam end meets them)."""
    has = np.zeros(n, bool)
    for r in np.flatnonzero(is_beam):
        for e in (0, 1):
            if not release[r, e]:
                has[rod_nodes[r, e]] = True
    return has


def assemble(x0, rod_nodes, EA, EI, is_beam, release, rods=None):
    """(3N, 3N) global stiffness, and the per-rod (T, k, L) used to recover end forces."""
    n = len(x0)
    K = np.zeros((3 * n, 3 * n))
    parts = {}
    rods = range(len(rod_nodes)) if rods is None else rods
    for r in rods:
        i, j = rod_nodes[r]
        d = x0[j] - x0[i]
        L = float(np.hypot(d[0], d[1]))
        T = rotation_matrix(d[0] / L, d[1] / L)
        k = element_stiffness(L, EA[r], EI[r] if is_beam[r] else 0.0, tuple(release[r]))
        kg = T.T @ k @ T
        dofs = np.r_[3 * i:3 * i + 3, 3 * j:3 * j + 3]
        K[np.ix_(dofs, dofs)] += kg
        parts[r] = (T, k, L, dofs)
    return K, parts


def solve_frame(x0, support, rod_nodes, EA, EI, is_beam, release, F, rest_length=None, rods=None):
    """Linear static solution of a plane frame.

    x0 (N, 2) [m]; support (N, 3) bool (x, y, rz); rod_nodes (R, 2); EA (R,) [N]; EI (R,)
    [N m²]; is_beam (R,) bool; release (R, 2) bool; F (N, 3) nodal forces [N] and moments [N m];
    rest_length (R,) [m] (default: the initial lengths; a different one is a pre-strain, as in
    engine/analysis/statics.py); rods: the rods present (default all).
    Returns dict u (N, 3) [m, m, rad], N (R,) axial force [N], moment (R, 2) [N m], shear (R,) [N],
    reaction (N, 3) [N, N, N m], rotation_dof (N,) bool."""
    x0 = np.asarray(x0, float)
    n = len(x0)
    rod_nodes = np.asarray(rod_nodes, int).reshape(-1, 2)
    R = len(rod_nodes)
    release = np.asarray(release, bool).reshape(R, 2)
    is_beam = np.asarray(is_beam, bool)
    rods = list(range(R)) if rods is None else [int(r) for r in rods]
    present = np.zeros(R, bool)
    present[rods] = True
    K, parts = assemble(x0, rod_nodes, EA, EI, is_beam, release, rods)
    rot = rotation_dofs(n, rod_nodes, is_beam & present, release)
    sup = np.asarray(support, bool).reshape(n, 3).copy()
    F = np.asarray(F, float).reshape(n, 3)
    # pre-strain: a rod whose rest length differs from its length starts with N0 = EA·ε0
    N0 = np.zeros(R)
    f0 = np.zeros((n, 3))
    if rest_length is not None:
        for r in rods:
            T, k, L, dofs = parts[r]
            N0[r] = EA[r] * (L - rest_length[r]) / rest_length[r]
            i, j = rod_nodes[r]
            e = T[0, :2]
            f0[i, :2] += N0[r] * e
            f0[j, :2] -= N0[r] * e
    rhs = (F + f0).reshape(-1)
    active = np.ones((n, 3), bool)
    active[:, 2] = rot
    free = (active & ~sup).reshape(-1)
    u = np.zeros(3 * n)
    if free.any():
        Kff = K[np.ix_(free, free)]
        # translations [N/m] and rotations [N m] mix units: judge singularity on the
        # diagonally scaled matrix D^-1/2 K D^-1/2
        dg = np.sqrt(np.where(np.diag(Kff) > 0, np.diag(Kff), 1.0))
        w, V = np.linalg.eigh(Kff / np.outer(dg, dg))
        if w.min() <= 1e-10 * max(np.abs(w).max(), 1e-300) or (np.diag(Kff) <= 0).any():
            mode = np.zeros(3 * n)
            mode[free] = V[:, 0] / dg
            mode /= np.abs(mode).max()
            raise Mechanism("the structure is a mechanism (it can move without straining a rod)", mode)
        u[free] = np.linalg.solve(Kff, rhs[free])
    reaction = (K @ u - rhs).reshape(n, 3)
    reaction[~(sup & active)] = 0.0
    Nf, M, V = N0.copy(), np.zeros((R, 2)), np.zeros(R)
    for r in rods:
        T, k, L, dofs = parts[r]
        f = k @ (T @ u[dofs])                # what the nodes exert on the rod, local axes
        Nf[r] += -f[0]
        if is_beam[r]:
            M[r] = (f[2], f[5])
            V[r] = f[1]                      # = (M_a + M_b)/L: no load along the span
    return {"u": u.reshape(n, 3), "N": Nf, "moment": M, "shear": V, "reaction": reaction,
            "rotation_dof": rot}


def solve(model, F=None, rods=None):
    """`solve_frame` on a model with beams (engine/model/beams.py): its full loads and gravity unless F
    (N, 3) is given."""
    bm = model.beams
    if F is None:
        F = np.zeros((model.n_particles, 3))
        F[:, :2] = model.external_force(np.inf)
        F[:, 2] = bm.external_moment(model, np.inf)
    support = np.concatenate([model.support, bm.rz[:, None]], axis=1)
    return solve_frame(model.x0, support, model.rod_nodes, model.EA, bm.EI, bm.is_beam,
                       bm.release, F, model.rest_length, rods)


# -- the stable step and static mode of a frame, from its stiffness above ---------------------
DENSE_DOFS = 1500        # free degrees of freedom up to which the exact ω_max is computed


def _frame_matrices(model):
    """(K, dofs, mass) of the frame at its initial geometry: the free, active degrees of freedom
    (indices into the 3N vector) and their masses (m for translations, J for rotations)."""
    b = model.beams
    K, _ = assemble(model.x0, model.rod_nodes, model.EA, b.EI, b.is_beam, b.release)
    n = model.n_particles
    active = np.ones((n, 3), bool)
    active[:, 2] = b.rotation_dof(model)
    sup = np.concatenate([model.support, b.rz[:, None]], axis=1)
    dofs = np.flatnonzero((active & ~sup).reshape(-1))
    mass = np.stack([model.mass, model.mass, b.inertia], axis=1).reshape(-1)
    return K, dofs, mass


def omega_max(model):
    """(ω_max [rad/s], the dof where its mode is largest) of the frame's free vibration:
    the largest eigenvalue of M^-1/2 K M^-1/2 (exact up to DENSE_DOFS free dofs, else the
    Gershgorin row bound, never below it)."""
    K, dofs, mass = _frame_matrices(model)
    if not len(dofs):
        return 0.0, -1
    m = mass[dofs]
    with np.errstate(divide="ignore"):
        s = 1.0 / np.sqrt(np.where(m > 0, m, np.inf))
    A = K[np.ix_(dofs, dofs)] * s[:, None] * s[None, :]
    if len(dofs) <= DENSE_DOFS:
        w, V = np.linalg.eigh(A)
        return float(np.sqrt(max(w[-1], 0.0))), int(dofs[np.argmax(np.abs(V[:, -1]))])
    rows = np.abs(A).sum(axis=1)
    return float(np.sqrt(rows.max())), int(dofs[np.argmax(rows)])


def critical_dt(model, effects=None):
    """The frame's stable step for the central-difference family: dt ≤ (2/ω)(√(1+ξ²) − ξ) with
    ω the highest frequency (bending, rotation and axial together) and ξ = c/(2ω), c the
    Gershgorin row bound of M^-1/2 C M^-1/2 (C the damping matrix: the stiffness matrix with
    EA → C and EI/L0 → C·L0²/12, the rule above), as engine/run/stability.py does for trusses.
    Returns (dt [s], particle, rod)."""
    w, dof = omega_max(model)
    if w <= 0:
        return np.inf, -1, -1
    c = 0.0
    if (effects is None or "damping" in effects) and np.any(model.damping > 0):
        b = model.beams
        # assemble's axial term is EA/L and its transverse one 12EI/L³: C·L0 and C·L0³/12 give C
        Cm, _ = assemble(model.x0, model.rod_nodes, model.damping * model.rest_length,
                         np.where(b.is_beam, bending_dashpot(model.damping, model.rest_length) * model.rest_length, 0.0),
                         b.is_beam & (model.damping > 0), b.release)
        _, dofs, mass = _frame_matrices(model)
        s = 1.0 / np.sqrt(np.where(mass[dofs] > 0, mass[dofs], np.inf))
        c = float((np.abs(Cm[np.ix_(dofs, dofs)]) * s[:, None] * s[None, :]).sum(axis=1).max())
    xi = c / (2.0 * w)
    dt = (2.0 / w) * (np.sqrt(1.0 + xi * xi) - xi)
    i = dof // 3
    at = np.flatnonzero((model.rod_nodes == i).any(axis=1))
    k = np.maximum(model.EA / model.rest_length, np.where(model.beams.is_beam, 12 * model.beams.EI / model.rest_length ** 3, 0))
    r = int(at[np.argmax(k[at])]) if len(at) else -1
    return float(dt), int(i), r


RELAX_OMEGA_DT = 0.5     # static mode: ω·dt of the fastest mode (the truss rule uses 1.0)


def relaxation_model(model, omega_dt=RELAX_OMEGA_DT):
    """Static mode's fictitious masses for a frame: each free dof's mass is its row sum of |K|
    over (ω·dt)², so that Gershgorin's bound on M⁻¹K keeps ω·dt ≤ omega_dt at dt = 1 (the truss
    rule 2S/ω² is this row sum for axial rods); translations take the larger of their x and y
    rows, rotations their own row (J). Frames take ω·dt = 0.5, not the trusses' 1.0: on a portal
    frame (fastest mode at ω·dt = 0.9993) the kinetic-energy peaks came every 3 iterations and
    the residual stayed at 3% of the load after 20,000 iterations; at 0.5 it was below 1e-6 of
    it within 2,000 (and at 0.25 within 4,000)."""
    from dataclasses import replace
    K, _, _ = _frame_matrices(model)
    rows = np.abs(K).sum(axis=1).reshape(-1, 3) / omega_dt ** 2
    m = np.maximum(rows[:, 0], rows[:, 1])
    m = np.where(m > 0, m, np.maximum(model.mass, 1.0))
    J = np.where(rows[:, 2] > 0, rows[:, 2], 1.0)
    return model.with_changes(mass=m, damping=np.zeros(model.n_rods),
                              body_mass=model.mass if model.body_mass is None else model.body_mass,
                              beams=replace(model.beams, inertia=J))
