"""The structure check (docs/numerics.md, docs/files.md): degree of static indeterminacy and the mechanisms.

Which particles are the structure: those attached to a rod or supported. A free particle with no
rod (a disc of a collision scene) is a body of its own, not a joint: it is left out, so a
collisions-only scene has nothing to check and no warnings.

Counting: j joints, m rods, r restrained components; the degree is m + r − d·j (d = 2 or 3).

Mechanisms: the null space of the compatibility matrix B (rod elongations = B u) on the free
components; it equals the null space of the linear stiffness K = Bᵀ diag(EA/L0) B for any
positive EA, so the check uses the unit-stiffness, purely geometric Bᵀ B (the answer cannot
depend on stiffness ratios). An eigenvalue counts as zero below TOL × the largest (Gershgorin
bound): a stable lattice of 1e5 rods has its smallest eigenvalue near 1e-5, round-off is near
1e-15. Small models (≤ DENSE_DOF free components) use a dense eigendecomposition (every
mechanism found); larger ones the sparse shift-invert Lanczos method (scipy eigsh on
Bᵀ B + σI, factorised once by SuperLU) for the max_modes + 1 smallest eigenvalues.

Rigid-body modes are found per connected part: the rigid motions (translations, rotation) that
its restraints leave free. The rest of the null space is internal mechanisms, made local by a
pivoted QR (each mode then moves one pivot component and holds the others), and described in
words: one node moving alone, a four-rod panel racking, or the nodes involved.
"""
from __future__ import annotations


import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from engine.analysis.frame_check import check_frame
from engine.analysis.stiffness_sparse import compatibility
from engine.analysis.structure import (DENSE_DOF, FORMAT, MAX_MODES, TOL, WARN_MAX,  # noqa: F401
                                       Mechanism, StructureCheck, structure_joints)

def check_structure(model, max_modes=MAX_MODES, rods=None, joints=None, hinges=None) -> StructureCheck:
    """The structure check of `model` (only the rods in `rods`, an index array or bool mask, if
    given; `joints` overrides which particles are joints — the collapse check keeps the joints of
    the intact structure when it removes rods). A frame (beams) counts rotations too, with
    `hinges` (R, 2) its plastic hinges (engine/analysis/frame_check.py)."""
    if getattr(model, "beams", None) is not None:
        return check_frame(model, max_modes, rods, joints, hinges)
    d = model.x0.shape[1]
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods)
    if rods.dtype == bool:
        rods = np.flatnonzero(rods)
    jmask = structure_joints(model) if joints is None else np.asarray(joints, bool)
    jid = np.flatnonzero(jmask)
    nj = len(jid)
    index = np.full(model.n_particles, -1)
    index[jid] = np.arange(nj)
    sup = model.support[jid]
    m, r = len(rods), int(sup.sum())
    degree = m + r - d * nj
    free_bodies = int(model.n_particles - nj)
    if nj == 0:
        return StructureCheck(d, 0, 0, 0, 0, True, [], "no structure: no rods and no supports "
                              f"({free_bodies} free particle{'' if free_bodies == 1 else 's'})", free_bodies=free_bodies)
    B = compatibility(model, rods, index, nj)
    free = np.flatnonzero(~sup.reshape(-1))
    parts = _parts(model, rods, index, nj)
    rigid, rigid_words = _rigid_modes(model, jid, sup, parts, max_modes)
    null, count = _null_space(B[:, free], max_modes + len(rigid))
    full = np.zeros((d * nj, null.shape[1]))
    full[free] = null
    internal = _internal_modes(full, rigid)
    mechs, vectors = [], []
    for vec, words in zip(rigid, rigid_words):
        mechs.append(Mechanism("rigid-body", words, _mode_dict(model, jid, vec)))
        vectors.append(_to_particles(model, jid, vec))
    for vec in internal:
        mechs.append(Mechanism("internal", _describe_internal(model, jid, index, rods, vec),
                               _mode_dict(model, jid, vec)))
        vectors.append(_to_particles(model, jid, vec))
    mechs, vectors = mechs[:max_modes], vectors[:max_modes]
    stable = count == 0
    message = _message(d, degree, stable, mechs, count)
    cables, slack = None, None
    if model.cables[rods].any():
        cables = taut_cables(model, rods, index, nj, free, count)
        struts = rods[~model.cables[rods]]
        B0 = compatibility(model, struts, index, nj)
        slack = _null_space(B0[:, free], 1)[1]          # mechanisms with every cable slack
        if cables:
            message += (f"; only while the cable{'s' if len(cables) > 1 else ''} "
                        f"{_name_list(cables, 8)} {'are' if len(cables) > 1 else 'is'} taut "
                        "(a slack cable restrains nothing)")
        elif slack > count:
            message += ("; it relies on its cables: with all of them slack it has "
                        f"{slack - count} more mechanism{'s' if slack - count > 1 else ''} "
                        "(a slack cable restrains nothing)")
    return StructureCheck(d, nj, m, r, degree, stable, mechs, message,
                          count=count, free_bodies=free_bodies, vectors=vectors, cables=cables,
                          slack_mechanisms=slack)


TAUT_MAX = 400   # cables tried one by one at most (each try is a null-space count)


def taut_cables(model, rods, index, nj, free, count) -> list:
    """The cables among `rods` without any one of which the structure has more mechanisms than
    `count`: a slack cable restrains nothing, so these must be taut for the stability the check
    reports. Beyond TAUT_MAX cables, all of them (not tried one by one)."""
    cable_rows = np.flatnonzero(model.cables[rods])
    if len(cable_rows) > TAUT_MAX:
        return [model.rod_ids[rods[k]] for k in cable_rows]
    out = []
    for k in cable_rows:
        keep = np.delete(rods, k)
        B = compatibility(model, keep, index, nj)
        if _null_space(B[:, free], 1)[1] > count:
            out.append(model.rod_ids[rods[k]])
    return out


def _message(d, degree, stable, mechs, n_found):
    count = f"m + r - {d}j = {degree}"
    if stable:
        if degree == 0:
            return "stable, statically determinate"
        return f"stable, statically indeterminate to degree {degree}"
    n = f"{n_found}"
    what = "; ".join(m.description for m in mechs[:3]) + ("; …" if n_found > 3 else "")
    crit = " — a critical form: enough rods, but some badly placed" if degree >= 0 else ""
    return f"unstable ({count}){crit}: {n} mechanism{'s' if n_found != 1 else ''}: {what}"


# ---------------------------------------------------------------------------- null space
def _null_space(Bf, max_modes):
    """(basis, count): an orthonormal basis (n_free, k ≤ max_modes) of the null space of Bf and
    the number of zero eigenvalues of Bf̃ᵀ Bf."""
    n = Bf.shape[1]
    if n == 0:
        return np.zeros((0, 0)), 0
    K = (Bf.T @ Bf).tocsc()
    scale = max(float(abs(K).sum(axis=1).max()), 1.0)    # Gershgorin bound of the largest eigenvalue
    tau = TOL * scale
    if n <= DENSE_DOF:
        w, V = np.linalg.eigh(K.toarray())
        zero = w < tau
        return V[:, zero][:, :max_modes], int(zero.sum())
    # Sylvester's law of inertia: K − τI = L D Lᵀ (a symmetric factorisation, diagonal pivots
    # only) has as many negative pivots as K has eigenvalues below τ — the mechanisms, counted
    # with one sparse factorisation
    lu = spla.splu((K - tau * sp.identity(n, format="csc")).tocsc(), permc_spec="MMD_AT_PLUS_A",
                   diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    if not (lu.perm_r == lu.perm_c).all():          # not symmetric after all: pivoted LU
        raise RuntimeError("structure check: the symmetric factorisation pivoted off the diagonal")
    count = int((lu.U.diagonal() < 0).sum())
    if count == 0:
        return np.zeros((n, 0)), 0
    # the modes: subspace (inverse) iteration with the same factors; (K − τI)⁻¹ maps the zero
    # eigenvalues to −1/τ, a thousand times and more beyond every other, so a few block solves
    # converge; Rayleigh–Ritz then keeps the vectors whose eigenvalue is below τ
    k = min(count, max_modes, n)
    X = np.random.default_rng(0).standard_normal((n, k))
    for _ in range(6):
        X = sla.orth(lu.solve(X))
    w, Y = np.linalg.eigh(X.T @ (K @ X))
    V = X @ Y
    if not (w < tau).all() and k < n - 1:   # a cluster of small eigenvalues: let Lanczos sort it
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
        w, V = spla.eigsh(K, k=k, sigma=tau, which="LM", OPinv=op, tol=1e-10)
    return sla.orth(V[:, w < tau]), count


def _parts(model, rods, index, nj):
    """(nj,) label of the connected part of each joint (joined by rods)."""
    a, b = index[model.rod_nodes[rods, 0]], index[model.rod_nodes[rods, 1]]
    g = sp.coo_matrix((np.ones(len(rods)), (a, b)), shape=(nj, nj))
    return csgraph.connected_components(g, directed=False)[1]


# ---------------------------------------------------------------------------- rigid-body modes
def _rigid_basis(x, d):
    """(n·d, nb) rigid motions of points x about their centroid: translations, then rotations."""
    n = len(x)
    rel = x - x.mean(axis=0)
    cols = []
    for a in range(d):
        t = np.zeros((n, d))
        t[:, a] = 1.0
        cols.append(t.ravel())
    axes = [2] if d == 2 else [0, 1, 2]
    for ax in axes:
        w = np.zeros(3)
        w[ax] = 1.0
        r3 = np.zeros((n, 3))
        r3[:, :d] = rel
        cols.append(np.cross(w, r3)[:, :d].ravel())
    return np.stack(cols, axis=1)


def _nullvec(G, n):
    if G.shape[0] == 0:
        return np.eye(n)
    return sla.null_space(G, rcond=1e-9)


def _name_list(ids, k=4):
    return ", ".join(ids[:k]) + (f" and {len(ids) - k} more" if len(ids) > k else "")


# ---------------------------------------------------------------------------- tie rules
# Every name a description prints is chosen by a rule that round-off cannot flip (see
# docs/numerics.md, "Structure check: tie rules"): values within TIE of the largest count as
# equal, and among equals the first in scene order (x before y before z) wins.
TIE = 1e-6


def _first_max(a):
    """Index of the first entry of |a| within TIE (relative) of its largest."""
    a = np.abs(np.asarray(a, float)).ravel()
    return int(np.flatnonzero(a >= a.max() * (1.0 - TIE))[0]) if a.size else 0


def _pivots(W, k):
    """k row indices of W chosen as a pivoted QR would (largest remaining norm first), with ties
    to the first row: a Gram–Schmidt on the rows, so the choice is round-off free."""
    R = np.array(W, float, copy=True)
    piv = []
    for _ in range(k):
        n = np.linalg.norm(R, axis=1)
        n[piv] = -1.0
        i = _first_max(np.maximum(n, 0.0))
        piv.append(i)
        q = R[i] / np.linalg.norm(R[i])
        R = R - np.outer(R @ q, q)
    return np.array(piv, int)


def _axis_words(v):
    v = v / np.abs(v).max()
    names = "xyz"
    nz = np.flatnonzero(np.abs(v) > 1e-9)
    if len(nz) == 1:
        return names[nz[0]]
    v = np.where(np.abs(v) > 1e-9, v, 0.0)       # round-off components print as 0
    return "(" + ", ".join(f"{c + 0.0:.3g}" for c in v / np.linalg.norm(v)) + ")"


def _rigid_modes(model, jid, sup, parts, max_modes):
    """Rigid motions each part's restraints leave free: full joint vectors and words."""
    d = model.x0.shape[1]
    nj = len(jid)
    n_parts = parts.max() + 1
    vecs, words = [], []
    size = float(np.ptp(model.x0[jid], axis=0).max()) or 1.0
    for p in range(n_parts):
        J = np.flatnonzero(parts == p)
        x = model.x0[jid[J]]
        R = _rigid_basis(x, d)
        restrained = sup[J].reshape(-1)
        allowed = _nullvec(R[restrained], R.shape[1])
        if allowed.shape[1]:
            # drop combinations that move nothing (a lone joint's rotation about itself, a bar's
            # spin about its own axis in 3D)
            _, sv, Vt = np.linalg.svd(R @ allowed, full_matrices=False)
            allowed = allowed @ Vt[sv > 1e-9 * max(sv.max(), 1e-300)].T
        if allowed.shape[1] == 0:
            continue
        ids = [model.particle_ids[i] for i in jid[J]]
        who = "" if n_parts == 1 else (f"node {ids[0]} is " if len(J) == 1 else f"the part {_name_list(ids)} is ")
        prefix = who
        nt = d
        # translations: the allowed motions with no rotation
        T = _nullvec(R[restrained][:, :nt], nt)
        T = _canonical(T)
        found = []
        for t in T.T:
            coef = np.zeros(R.shape[1])
            coef[:nt] = t
            found.append((R @ coef, f"{prefix}free to translate along {_axis_words(t)}"))
        n_rot = allowed.shape[1] - T.shape[1]
        if n_rot > 0:
            # rotations: allowed motions orthogonal to the translations found
            coefs = allowed.copy()
            if T.shape[1]:
                Tc = np.zeros((R.shape[1], T.shape[1]))
                Tc[:nt] = T
                coefs = coefs - Tc @ (Tc.T @ coefs)
            coefs = sla.orth(coefs)[:, :n_rot]
            # rotation axes along the coordinate axes where they can be (pivoted QR on the
            # rotation parts: each mode turns about one pivot axis and not the others)
            W = coefs[nt:, :]
            piv = _pivots(W, n_rot)
            coefs = coefs @ np.linalg.inv(W[piv, :])
            coefs = coefs[:, np.argsort([_first_max(col) for col in coefs[nt:, :].T], kind="stable")]
            for c in coefs.T:
                found.append(_rotation(model, jid, J, x, R, c, T, d, size, prefix))
        for v, w in found:
            full = np.zeros((nj, d))
            full[J] = v.reshape(-1, d)
            vecs.append(full.ravel())
            words.append(w)
        if len(vecs) > max_modes:
            break
    return vecs, words


def _canonical(T):
    """A translation basis along the coordinate axes when it spans them."""
    if T.shape[1] == T.shape[0]:
        return np.eye(T.shape[0])
    out = []
    for t in T.T:
        k = _first_max(t)
        out.append(t / t[k] * np.sign(t[k]) if t[k] else t)
    return np.stack([o / np.linalg.norm(o) for o in out], axis=1) if out else T


def _rotation(model, jid, J, x, R, c, T, d, size, prefix):
    """A rotation mode with its centre at (or nearest to) a joint, and its words."""
    nt = d
    xc = x.mean(axis=0)
    if d == 2:
        c = c / c[2]
        tx, ty = c[0], c[1]
        p = np.array([xc[0] - ty, xc[1] + tx])
        # adding an allowed translation moves the centre along n = perp(τ): take the centre
        # nearest to a joint
        dirs = [np.array([-t[1], t[0]]) for t in T.T]
        # (ties, e.g. a free body: the joint nearest the first centre, the centroid)
        best, best_q, best_p = (np.inf, np.inf), 0, p
        for q in range(len(x)):
            pq = p.copy()
            for n in dirs:
                pq = pq + ((x[q] - pq) @ n) * n
            key = (round(float(np.linalg.norm(x[q] - pq)) / size, 9),
                   round(float(np.linalg.norm(x[q] - p)) / size, 9))
            if key < best:
                best, best_q, best_p = key, q, pq
        best = best[0] * size
        rel = x - best_p
        v = np.stack([-rel[:, 1], rel[:, 0]], axis=1).ravel()
        name = model.particle_ids[jid[J[best_q]]]
        at = name if best <= 1e-6 * size else f"a point near {name} ({best_p[0]:.3g}, {best_p[1]:.3g})"
        return v, f"{prefix}free to rotate about {at}"
    w = c[nt:]
    v = R @ c
    # the joint that moves least is nearest the axis; joints on it (within TIE of the least
    # motion) tie: a supported one first, then the first in scene order
    amp = np.linalg.norm(v.reshape(-1, d), axis=1)
    near = np.flatnonzero(amp <= amp.min() + TIE * amp.max())
    held = [k for k in near if model.support[jid[J[k]]].any()]
    q = int(held[0] if held else near[0])
    name = model.particle_ids[jid[J[q]]]
    where = "through" if amp[q] <= 1e-6 * amp.max() else "near"
    return v, f"{prefix}free to rotate about an axis along {_axis_words(w)} {where} {name}"


# ---------------------------------------------------------------------------- internal modes
def _internal_modes(full, rigid):
    """The null space less the rigid motions, as local modes (pivoted QR)."""
    if full.shape[1] == 0:
        return []
    N = full
    if rigid:
        Q = sla.orth(np.stack(rigid, axis=1))
        N = N - Q @ (Q.T @ N)
    U, s, _ = np.linalg.svd(N, full_matrices=False)
    k = int((s > 1e-6).sum())
    if k == 0:
        return []
    U = U[:, :k]
    piv = _pivots(U, k)
    local = U @ np.linalg.inv(U[piv, :])
    local[np.abs(local) < 1e-10 * np.abs(local).max()] = 0.0
    return [local[:, i] for i in range(k)]


def _describe_internal(model, jid, index, rods, vec):
    d = model.x0.shape[1]
    u = vec.reshape(-1, d)
    amp = np.linalg.norm(u, axis=1)
    ids = [model.particle_ids[i] for i in jid]
    top = _first_max(amp)
    if amp[top] ** 2 >= 0.9 * (amp ** 2).sum():
        return f"node {ids[top]} can move without stretching a rod"
    panel = _racking_panel(model, jid, index, rods, u, amp)
    if panel:
        return f"the panel {'-'.join(ids[k] for k in panel)} can rack"
    moving = [ids[k] for k in np.flatnonzero(amp > 0.05 * amp.max())]
    return f"internal mechanism involving nodes {_name_list(moving, 6)}"


def _racking_panel(model, jid, index, rods, u, amp, limit=4000):
    """A four-rod panel a-b-c-d whose diagonals change length in the mode (the panel racks)."""
    if len(rods) > limit:
        return None
    nbr = {}
    for r in rods:
        a, b = index[model.rod_nodes[r]]
        nbr.setdefault(a, set()).add(b)
        nbr.setdefault(b, set()).add(a)
    x = model.x0[jid]
    moving = set(np.flatnonzero(amp > 0.05 * amp.max()))
    best, best_rate = None, 0.05 * amp.max()
    for a in sorted(nbr):
        ns = sorted(nbr[a])
        for i1, b in enumerate(ns):
            for dd in ns[i1 + 1:]:
                for c in sorted((nbr[b] & nbr[dd]) - {a}):
                    quad = (a, b, c, dd)
                    if not moving & set(quad) or min(quad) != a:
                        continue
                    rate = 0.0
                    for p, q in ((a, c), (b, dd)):
                        e = x[q] - x[p]
                        rate = max(rate, abs(e @ (u[q] - u[p])) / np.linalg.norm(e))
                    if rate > best_rate * (1 + 1e-9):
                        best, best_rate = quad, rate
    return best


# ---------------------------------------------------------------------------- output
def _normalised(vec, d):
    u = vec.reshape(-1, d)
    k = _first_max(u)
    big = u.flat[k]
    return u / big if big else u


def _mode_dict(model, jid, vec):
    d = model.x0.shape[1]
    u = _normalised(vec, d)
    out = {}
    for k, i in enumerate(jid):
        if np.abs(u[k]).max() > 1e-6:
            out[model.particle_ids[i]] = [round(float(c), 9) + 0.0 for c in u[k]]
    return out


def _to_particles(model, jid, vec):
    d = model.x0.shape[1]
    full = np.zeros((model.n_particles, d))
    full[jid] = _normalised(vec, d)
    return full


RUN_CHECK_MAX_DOF = 20_000   # a run's check searches internal mechanisms up to this many free components


def run_warnings(model) -> list:
    """The check's warnings for `fpm run`/`render`/`view`: the full check up to RUN_CHECK_MAX_DOF
    free components (0.1 s at that size, measured); above it only the rigid-body motions the supports
    leave free (linear in the model size; `fpm check` does the full search at any size)."""
    jmask = structure_joints(model)
    n_free = int((~model.support[jmask]).sum())
    if n_free <= RUN_CHECK_MAX_DOF:
        return check_structure(model).warnings()
    jid = np.flatnonzero(jmask)
    index = np.full(model.n_particles, -1)
    index[jid] = np.arange(len(jid))
    rods = np.arange(model.n_rods)
    parts = _parts(model, rods, index, len(jid))
    _, words = _rigid_modes(model, jid, model.support[jid], parts, MAX_MODES)
    c = StructureCheck(model.x0.shape[1], len(jid), len(rods), 0, 0, not words,
                       [Mechanism("rigid-body", w, {}) for w in words[:MAX_MODES]], "", count=len(words))
    return c.warnings()
