"""Sparse compatibility and stiffness matrices of a truss, and a sparse direct-stiffness solve.

The compatibility matrix B (rods × d·N) maps nodal displacements to rod elongations:
row r has −eᵀ on its first node and +eᵀ on its second (e the unit vector in the initial
geometry). The linear stiffness is K = Bᵀ diag(EA/L0) B. Both are assembled with
scipy.sparse in O(R), so models of 1e5–1e6 rods fit where the dense `statics.stiffness`
(O(N²) memory) does not.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

MECHANISM = "the structure is a mechanism (it can move without straining a rod)"


class Mechanism(ValueError):
    """The structure can move without straining a rod (K_ff is singular)."""

    def __init__(self, msg, mode=None):
        super().__init__(msg)
        self.mode = mode


def unit_vectors(model, rods):
    i, j = model.rod_nodes[rods, 0], model.rod_nodes[rods, 1]
    d = model.x0[j] - model.x0[i]
    L = np.sqrt((d ** 2).sum(axis=1))
    # a rod of zero length (possible mid-edit in the window) restrains nothing at first order
    return d / np.where(L > 0, L, 1.0)[:, None], L


def compatibility(model, rods=None, node_index=None, n_nodes=None):
    """(len(rods), d·n_nodes) CSR matrix B: elongation = B u. `node_index` maps model particle
    indices to matrix node numbers (default: the identity)."""
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods, int)
    d = model.x0.shape[1]
    if node_index is None:
        node_index = np.arange(model.n_particles)
        n_nodes = model.n_particles
    e, _ = unit_vectors(model, rods)
    a = node_index[model.rod_nodes[rods, 0]]
    b = node_index[model.rod_nodes[rods, 1]]
    m = len(rods)
    row = np.repeat(np.arange(m), 2 * d)
    comp = np.arange(d)
    col = np.concatenate([(a[:, None] * d + comp[None, :]), (b[:, None] * d + comp[None, :])], axis=1)
    val = np.concatenate([-e, e], axis=1)
    return sp.csr_matrix((val.ravel(), (row, col.ravel())), shape=(m, d * n_nodes))


def stiffness(model, rods=None, EA=None):
    """(d·N, d·N) CSR linear stiffness of the given rods (default: all)."""
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods, int)
    EA = model.EA if EA is None else EA
    B = compatibility(model, rods)
    k = EA[rods] / model.rest_length[rods]
    return (B.T @ sp.diags(k) @ B).tocsr()


def solve_many(model, loads, rods=None, support=None):
    """Linear static solutions for several load cases with one factorisation.
    loads: (C, N, d) nodal loads [N] (no pre-strain; rest lengths as in the model are ignored).
    Returns rod forces (C, R) [N] (0 for rods not in `rods`) and displacements (C, N, d) [m].
    Raises Mechanism when K_ff is singular."""
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods, int)
    support = model.support if support is None else support
    n, d = model.x0.shape
    K = stiffness(model, rods)
    free = np.flatnonzero(~support.reshape(-1))
    Kff = K[free][:, free].tocsc()
    loads = np.asarray(loads, float).reshape(len(loads), n * d)
    U = np.zeros_like(loads)
    if len(free):
        try:
            lu = spla.splu(Kff)
        except RuntimeError:
            raise Mechanism(MECHANISM)
        diag = np.abs(lu.U.diagonal())
        if diag.min() <= 1e-10 * max(diag.max(), 1e-300):
            raise Mechanism(MECHANISM)
        U[:, free] = lu.solve(loads[:, free].T).T
    B = compatibility(model, rods)
    N = np.zeros((len(loads), model.n_rods))
    N[:, rods] = (B @ U.T).T * (model.EA[rods] / model.rest_length[rods])
    return N, U.reshape(len(loads), n, d)


def solve(model, F, rods=None, support=None, EA=None):
    """`statics.solve` on sparse matrices (models beyond statics.DENSE_MAX): the same linear
    solution with pre-strain forces of rods whose rest length differs from the initial distance.
    Returns dict u (N, d) [m], N (R,) [N], reaction (N, d) [N]."""
    n, d = model.x0.shape
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods, int)
    support = model.support if support is None else support
    EA = model.EA if EA is None else EA
    e, L = unit_vectors(model, rods)
    N0 = np.zeros(model.n_rods)
    N0[rods] = EA[rods] * (L - model.rest_length[rods]) / model.rest_length[rods]
    f0 = np.zeros((n, d))
    np.add.at(f0, model.rod_nodes[rods, 0], N0[rods, None] * e)
    np.add.at(f0, model.rod_nodes[rods, 1], -N0[rods, None] * e)
    rhs = (np.asarray(F, float) + f0).reshape(-1)
    K = stiffness(model, rods, EA)
    free = np.flatnonzero(~support.reshape(-1))
    u = np.zeros(n * d)
    if len(free):
        Kff = K[free][:, free].tocsc()
        try:
            lu = spla.splu(Kff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
        except RuntimeError:
            raise Mechanism(MECHANISM)
        piv = np.abs(lu.U.diagonal())
        if piv.min() <= 1e-10 * max(piv.max(), 1e-300):
            raise Mechanism(MECHANISM)
        u[free] = lu.solve(rhs[free])
    reaction = (K @ u - rhs).reshape(n, d)
    reaction[~support] = 0.0
    B = compatibility(model, rods)
    N = N0.copy()
    N[rods] += (B @ u) * (EA[rods] / model.rest_length[rods])
    return {"u": u.reshape(n, d), "N": N, "reaction": reaction}
