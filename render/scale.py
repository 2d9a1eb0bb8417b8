"""The colour scale of every picture (render, window, force method, lesson): one rule, one place.

    F_max = the largest |N| the scene reaches: the linear (small-displacement) solution over
                 the whole load history (every ramp end and schedule point: the solution is linear
                 in the loads and the loads piecewise linear in time, so its extremes sit on
                 those points), each rod's force capped at its yield force in that direction,
                 and, for models of up to DENSE_MAX_PARTICLES, the elastic–plastic path of the
                 nodal loads up to their full value (an elastic member beside yielding ones takes
                 their share: a square pyramid with one weak leg, Fy 30 kN, has −45.7 kN in an
                 elastic leg); of the structure only: the rod-connected parts that hold a support
                 (free discs and free-flying rod bodies are no part of it);
            or, where larger, the run's largest |N| (an animation's frames: an impact, the
                 overshoot of a sudden load), so no rod saturates in the pictures of a run;
            else (a mechanism, or a model too large for the solve) the largest yield force, else
                 the largest |N| seen;
            yield forces within ±F_max are marked on the colour bar (yield_marks): a 3D boom
                 whose chords yield at 900 kN while carrying 141 kN is scaled to 141 kN, not
                 drawn pale at ±900 kN;
    never below a floor of a quarter of the largest nodal load over the history (1 N without loads).

`colour_scale_for(model, seen=None)` returns F_max [N]; `linear_envelope(model)` the linear
solutions at the history's key times (also used by the camera). No eigenvalue solve: a Cholesky
factorisation (small models) or conjugate gradients (larger ones) both solve and detect a mechanism
(the factorisation fails on a singular K_ff; CG does not converge).
"""
from __future__ import annotations

import numpy as np

ENVELOPE_MAX_PARTICLES = 2000   # above: no linear solution (the colour scale falls back to what is seen)
DENSE_MAX_PARTICLES = 60        # up to here a dense Cholesky; above, conjugate gradients with the rods'
                                # stiffness applied rod by rod (a dense LAPACK call of 800² took seconds
                                # on a loaded 2-core host while OpenBLAS threads fought for the cores)
_cache = {"model": None, "value": None}


def history_times(model):
    """Times at which the loads have their corners: 0, ramp ends, schedule points, a moving load
    on each particle of its path, the end."""
    ts = {0.0}
    for k in range(model.n_loads):
        if model.load_ramp[k] > 0:
            ts.add(float(model.load_ramp[k]))
        elif model.load_sched_start[k] >= 0:
            s0, n = model.load_sched_start[k], model.load_sched_len[k]
            ts.update(float(t) for t in model.sched_t[s0:s0 + n])
    for m in range(getattr(model, "n_moving", 0)):
        # a moving load at each particle of its path (the solution is linear in between) and at
        # its factor's corners: without these the envelope missed it and the scale came from the
        # sampled frames (--frames changed it)
        if model.move_ramp[m] > 0:
            ts.add(float(model.move_ramp[m]))
        elif model.move_sched_start[m] >= 0:
            s0, n = model.move_sched_start[m], model.move_sched_len[m]
            ts.update(float(t) for t in model.sched_t[s0:s0 + n])
        p0, n = model.move_path_start[m], model.move_path_len[m]
        ts.update(float(model.move_start[m] + s / model.move_speed[m]) for s in model.path_s[p0:p0 + n])
    ts.add(float(model.settle_time) + 1.0)     # after the last corner: held
    return sorted(ts)


def history_loads(model):
    """(K, N, d) nodal load vectors (gravity included) at the history's key times.
    Moving loads (docs/scene-format.md): add one vector per position where the load sits on a path particle
    here (the linear solution is piecewise linear between them), e.g.
    `for F in model.moving_load_positions(): out.append(F)`."""
    out = [model.external_force(t) for t in history_times(model)]
    moving = getattr(model, "moving_load_vectors", None)      # hook for the moving-load helper
    if callable(moving):
        out += [np.asarray(F, float) + model.mass[:, None] * model.gravity[None, :] for F in moving()]
    return np.array(out).reshape(-1, model.n_particles, model.x0.shape[1])


def load_peak(model):
    """Largest |nodal load| on any particle over the load history [N] (gravity included)."""
    if not model.n_particles:
        return 0.0
    F = history_loads(model)
    return float(np.sqrt((F ** 2).sum(axis=2)).max()) if F.size else 0.0


def linear_envelope(model):
    """Linear solutions at the history's key times: {"u": (K, N, d), "N": (K, R)}, or None for a
    mechanism, a model without rods, or one above ENVELOPE_MAX_PARTICLES. Cached for the last model."""
    if _cache["model"] is model:
        return _cache["value"]
    val = None
    if model.n_rods and 0 < model.n_particles <= ENVELOPE_MAX_PARTICLES:
        val = _solve_many(model, history_loads(model))
    _cache["model"], _cache["value"] = model, val
    return val


def _solve_many(model, loads):
    n, dim = model.x0.shape
    a, b = model.rod_nodes[:, 0], model.rod_nodes[:, 1]
    d = model.x0[b] - model.x0[a]
    L = np.hypot(d[:, 0], d[:, 1])
    for c in range(2, dim):
        L = np.hypot(L, d[:, c])
    e = d / L[:, None]
    k = model.EA / model.rest_length
    N0 = model.EA * (L - model.rest_length) / model.rest_length          # pre-strain forces
    f0 = np.zeros((n, dim))
    np.add.at(f0, a, N0[:, None] * e)
    np.add.at(f0, b, -N0[:, None] * e)
    part = supported_parts(model)
    if not part.any():
        return None                      # no supported structure: nothing to solve
    free = ~model.support & part[:, None]
    rhs = (loads + f0[None]) * free[None]
    if not free.any():
        U = np.zeros_like(rhs)
    elif n <= DENSE_MAX_PARTICLES:
        U = _dense(n, a, b, e, k, free, rhs)
    else:
        U = _cg(n, a, b, e, k, free, rhs)
    if U is None:
        return None
    du = U[:, b] - U[:, a]
    N = N0[None] + k[None] * (du * e[None]).sum(axis=2)
    return {"u": U, "N": N}


def supported_parts(model):
    """(N,) bool: particles of a rod-connected part that holds at least one support (the
    structure whose linear solution sets the scale)."""
    n = model.n_particles
    root = np.arange(n)

    def find(i):
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i
    for a, b in model.rod_nodes:
        ra, rb = find(a), find(b)
        if ra != rb:
            root[ra] = rb
    comp = np.array([find(i) for i in range(n)])
    on_rod = np.zeros(n, bool)
    on_rod[model.rod_nodes.ravel()] = True
    held = np.unique(comp[model.support.any(axis=1) & on_rod])
    return on_rod & np.isin(comp, held)


def _dense(n, a, b, e, k, free, rhs):
    dim = e.shape[1]
    kee = k[:, None, None] * e[:, :, None] * e[:, None, :]              # (R, d, d)
    K = np.zeros((n, dim, n, dim))
    for i_, j_, s in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
        np.add.at(K, (i_, slice(None), j_), s * kee)
    fr = free.reshape(-1)
    Kff = K.reshape(dim * n, dim * n)[np.ix_(fr, fr)]
    scale = max(float(np.abs(np.diag(Kff)).max()), 1e-300)
    try:
        C = np.linalg.cholesky(Kff)
    except np.linalg.LinAlgError:
        return None
    if np.diag(C).min() ** 2 <= 1e-10 * scale:
        return None
    U = np.zeros((len(rhs), dim * n))
    y = np.linalg.solve(C, rhs.reshape(len(rhs), -1)[:, fr].T)
    U[:, fr] = np.linalg.solve(C.T, y).T
    return U.reshape(len(rhs), n, dim)


def _cg(n, a, b, e, k, free, rhs, tol=1e-9, max_iter=None):
    """Jacobi-preconditioned conjugate gradients on all right-hand sides at once; None when it
    does not converge (a mechanism, or too ill-conditioned to trust)."""
    mask = free[None].astype(float)
    dim = e.shape[1]

    def K(u):
        ext = k * ((u[:, b] - u[:, a]) * e[None]).sum(axis=2)            # (K, R)
        out = np.zeros_like(u)
        for c in range(dim):
            w = ext * e[None, :, c]
            for q in range(len(u)):
                out[q, :, c] = np.bincount(a, -w[q], n) + np.bincount(b, w[q], n)
        return out * mask

    diag = np.zeros((n, dim))
    for c in range(dim):
        kc = k * e[:, c] ** 2
        diag[:, c] = np.bincount(a, kc, n) + np.bincount(b, kc, n)
    if np.any(diag[free] <= 0):
        return None                      # a free component no rod restrains
    Minv = np.where(free, 1.0 / np.where(diag > 0, diag, 1.0), 0.0)[None]
    x = np.zeros_like(rhs)
    r = rhs.copy()
    z = Minv * r
    p = z.copy()
    rz = (r * z).sum(axis=(1, 2))
    bnorm = np.sqrt((rhs ** 2).sum(axis=(1, 2)))
    done = bnorm == 0
    max_iter = max_iter or int(min(4000, 20 * np.sqrt(2 * n) + 10 * np.sqrt(n) * 8))
    for _ in range(max_iter):
        Kp = K(p)
        pKp = (p * Kp).sum(axis=(1, 2))
        if np.any(pKp[~done] <= 0):
            return None
        alpha = np.where(done, 0.0, rz / np.where(pKp > 0, pKp, 1.0))
        x += alpha[:, None, None] * p
        r -= alpha[:, None, None] * Kp
        rn = np.sqrt((r ** 2).sum(axis=(1, 2)))
        done = done | (rn <= tol * np.maximum(bnorm, 1e-300))
        if done.all():
            return x
        z = Minv * r
        rz_new = (r * z).sum(axis=(1, 2))
        beta = np.where(done, 0.0, rz_new / np.where(rz > 0, rz, 1.0))
        p = z + beta[:, None, None] * p
        rz = rz_new
    return None


def yield_force(model):
    """Largest finite yield force of any rod [N], 0 if no rod yields."""
    if not model.n_rods:
        return 0.0
    fy = np.concatenate([model.yield_tension, model.yield_compression])
    fy = fy[np.isfinite(fy)]
    return float(fy.max()) if len(fy) else 0.0


def reach_peak(model):
    """(F, source): the largest |N| [N] the scene's loads reach, or (None, None) without a linear
    solution. Each rod's force in each direction is the linear envelope's, capped at the rod's
    yield force in that direction (a rod never carries more), together with, up to
    DENSE_MAX_PARTICLES, the elastic–plastic path of the nodal loads to their full value
    (engine.analysis.collapse.forces_along_path: once a rod yields the others carry its share). source is
    "yield" when the peak is a yield force, else "linear"."""
    env = linear_envelope(model)
    if env is None or not env["N"].size:
        return None, None
    N = env["N"]
    limited = np.isfinite(model.yield_tension).any() or np.isfinite(model.yield_compression).any()
    if limited and model.n_loads and model.n_particles <= DENSE_MAX_PARTICLES:
        from engine.analysis.collapse import forces_along_path
        N = np.concatenate([N, forces_along_path(model, 1.0)])
    ten = np.minimum(np.maximum(N, 0.0), model.yield_tension[None, :]).max(axis=0)
    com = np.minimum(np.maximum(-N, 0.0), model.yield_compression[None, :]).max(axis=0)
    peak = float(max(ten.max(), com.max(), 0.0))
    at_yield = bool(np.any((ten == peak) & (model.yield_tension == peak))
                    or np.any((com == peak) & (model.yield_compression == peak)))
    return peak, ("yield" if at_yield and peak > 0 else "linear")


def colour_scale_for(model, seen=None, explain=False):
    """F_max [N] of the symmetric colour scale, by the module's rule: the forces the scene reaches
    (reach_peak: the linear peak over the load history, each rod capped at its yield force, with
    the elastic-plastic redistribution), or the run's when it reaches more (`seen`, the largest
    |N| of an animation's frames: an impact, a dynamic overshoot, a collapse); without a linear
    solution the largest yield force, else what is seen. Never below the floor.
    explain=True returns (F_max, source), source "linear", "yield", "run", "seen" or "floor"."""
    floor = 0.25 * load_peak(model) if model.n_particles else 0.0
    floor = floor if floor > 0 else 1.0
    val, src = reach_peak(model)
    if not val:
        fy = yield_force(model)
        val, src = (fy, "yield") if fy > 0 else (float(seen or 0.0), "seen")
    if seen is not None and seen > val * (1 + 1e-9) and src != "seen":
        val, src = float(seen), "run"
    if not val > floor:
        val, src = floor, "floor"
    return (val, src) if explain else val


def yield_marks(model, fmax, most=6):
    """The yield forces within the scale, signed (tension +, compression −) [N], for the marks on
    the colour bar: the distinct finite limits with |F_y| ≤ F_max (at most `most`, the largest)."""
    if not model.n_rods:
        return []
    yt = model.yield_tension[np.isfinite(model.yield_tension)]
    yc = model.yield_compression[np.isfinite(model.yield_compression)]
    vals = np.concatenate([yt, -yc])
    vals = vals[np.abs(vals) <= fmax * (1 + 1e-9)]
    if not len(vals):
        return []
    uniq = np.unique(np.round(vals / max(fmax, 1e-300), 4)) * fmax
    return sorted(uniq[np.argsort(-np.abs(uniq))][:most].tolist())
