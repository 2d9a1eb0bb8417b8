"""Influence lines (docs/files.md): the force in one rod for a unit downward load (1 N) travelling
along a path of particles, shared between the end particles of the segment it is on in
proportion to its position (a simply supported deck stringer between panel points). On a frame
(docs/frames.md) the quantity may also be a beam's end moment (`moment`, at its start or end,
counter-clockwise on the beam's end, as the result file's) or its shear (`shear`, the result
file's (M_start + M_end)/L): `exact` from the frame solve (engine/analysis/frame_statics.py),
`values` from engine runs of the frame (engine/lessons/frame_stages.py).

`exact`: the direct-stiffness solution (sparse, one factorisation for every position).
`values`: engine runs to static equilibrium in the linear range (static mode: dynamic relaxation
with kinetic damping), one per sampled position, as the force method's stages (engine/lessons/force_method.py): the load scaled so the peak strain is about
1e-5, the rod forces scaled back. A position whose load goes straight into a support (every
loaded component restrained) strains nothing: its value is 0 without a run.
Between two panel points the line is straight (the load is shared linearly), so its extremes —
the envelope of a unit moving load — are at the path's particles.
"""
from __future__ import annotations

import numpy as np

from engine.analysis import statics
from engine.lessons.force_method import TARGET_STRAIN, _stage_model, run_to_equilibrium, stage_settings
from engine.run.runner import make_simulation
from engine.analysis.stiffness_sparse import solve_many
from engine.model.beams import ENDS, end_index

FORMAT = "fpm-influence/1"


class InfluenceError(ValueError):
    """Bad --rod/--path (one line, for the user)."""


MAX_POSITIONS = 1000       # sampled positions (engine runs to equilibrium) of one influence line
QUANTITIES = ("axial", "moment", "shear")
UNITS = {"axial": "N/N", "moment": "N m/N", "shear": "N/N"}


def parse_quantity(model, rod, quantity="axial", end=None):
    """(rod index, quantity, end index or None) from --rod, --quantity and --end (start, end or
    the id of one of the rod's end particles); one line for what the rod does not have."""
    if quantity not in QUANTITIES:
        raise InfluenceError(f"--quantity: expected {'|'.join(QUANTITIES)}, got '{quantity}'")
    if rod not in model.rod_ids:
        raise InfluenceError(f"--rod: no rod '{rod}' in the scene")
    r = model.rod_ids.index(rod)
    b = getattr(model, "beams", None)
    if quantity != "axial" and (b is None or not b.is_beam[r]):
        raise InfluenceError(f"--quantity {quantity}: rod '{rod}' is not a beam (type: beam); "
                             "a truss rod carries an axial force only (--quantity axial)")
    if quantity != "moment":
        if end is not None:
            raise InfluenceError(f"--end: only --quantity moment has an end (the {quantity} force is the "
                                 "same all along the rod: no loads act along its span)")
        return r, quantity, None
    if end is None:
        raise InfluenceError(f"--quantity moment: name the end of '{rod}' with --end start|end "
                             "(or the id of its end particle)")
    e = end_index(model, r, end)
    if e is not None:
        return r, quantity, e
    names = [model.particle_ids[i] for i in model.rod_nodes[r]]
    raise InfluenceError(f"--end: expected start, end, {names[0]} or {names[1]} (the ends of '{rod}'), got '{end}'")


def parse_path(model, names):
    if len(names) < 2:
        raise InfluenceError(f"--path: needs at least two particles, got {','.join(names) or 'none'}")
    idx, where = [], {pid: i for i, pid in enumerate(model.particle_ids)}   # a long path on a large model
    for k, n in enumerate(names):
        if n not in where:
            raise InfluenceError(f"--path: no particle '{n}' in the scene (item {k + 1})")
        idx.append(where[n])
        if k and idx[-1] == idx[-2]:
            raise InfluenceError(f"--path: '{n}' twice in a row (a segment of zero length)")
    return idx


def sample(model, path, per_segment=2):
    """Positions along the path [m] with their segment and fraction: every path particle and
    per_segment − 1 evenly spaced points inside each segment (2: the midpoints)."""
    x = model.x0[path]
    seg_len = np.sqrt(((x[1:] - x[:-1]) ** 2).sum(axis=1))
    start = np.concatenate([[0.0], np.cumsum(seg_len)])
    pos, seg, frac = [], [], []
    for s in range(len(path) - 1):
        for k in range(per_segment):
            a = k / per_segment
            pos.append(start[s] + a * seg_len[s]); seg.append(s); frac.append(a)
    pos.append(start[-1]); seg.append(len(path) - 2); frac.append(1.0)
    return np.array(pos), np.array(seg), np.array(frac)


def unit_loads(model, path, seg, frac):
    """(P, N, d) nodal loads of the unit downward load at each sampled position [N] (down: −y in
    2D, −z in 3D, the last axis)."""
    F = np.zeros((len(seg), model.n_particles, model.x0.shape[1]))
    up = model.x0.shape[1] - 1
    for p, (s, a) in enumerate(zip(seg, frac)):
        F[p, path[s], up] -= 1.0 - a
        F[p, path[s + 1], up] -= a
    return F


def _unstrained(model):
    d = model.x0[model.rod_nodes[:, 1]] - model.x0[model.rod_nodes[:, 0]]
    return model.with_changes(rest_length=np.sqrt((d ** 2).sum(axis=1)))


def engine_forces(model, path, F, N_exact, tolerance=1e-10, progress=None):
    """(P, R) rod forces per unit load from engine runs to equilibrium in the linear range, one
    per load case (static mode, as the force method's stages), and the steps they took. One
    simulation serves every case (its loads are the path particles, re-uploaded per case: the
    kernels compile once). `progress(done, total)` after each case."""
    nodes = np.array(sorted(set(path)), np.int32)
    probe = np.zeros_like(F[0])
    probe[nodes, -1] = -1.0
    base = _stage_model(model, np.arange(model.n_rods), model.support, probe)
    st = stage_settings(base, tolerance)
    sim = None
    out_N, steps = np.zeros((len(F), model.n_rods)), 0
    free = ~model.support
    for p in range(len(F)):
        if np.any(F[p][free]):             # else the load goes straight into a support: 0
            peak = float(np.abs(N_exact[p] / model.EA).max())
            k = TARGET_STRAIN / peak if peak > 0 else 1.0
            case = base.with_changes(load_force=F[p][nodes] * k)
            # every case as make_simulation sets up the first: its threshold (never below the
            # round-off floor) and its increment plan
            sim = make_simulation(case, st, reuse=sim)
            out = run_to_equilibrium(sim, st, "an engine run", InfluenceError)
            out_N[p] = out.derived["rod_force"] / k
            steps += out.steps
        if progress:
            progress(p + 1, len(F))
    return out_N, steps


def influence(model, rod, path_names, per_segment=2, engine=True, envelope=False, progress=None,
              quantity="axial", end=None) -> dict:
    r, quantity, e = parse_quantity(model, rod, quantity, end)
    path = parse_path(model, path_names)
    if getattr(model, "beams", None) is not None:
        return frame_influence(model, r, quantity, e, path, path_names, per_segment, engine, envelope, progress)
    model = _unstrained(model)               # forces from the unit load alone (no pre-strain)
    pos, seg, frac = sample(model, path, per_segment)
    if engine and len(pos) > MAX_POSITIONS:     # one engine run each: 20,001 ran for hours, silently
        raise InfluenceError(f"--path: {len(pos):,} sampled positions would take as many engine runs; "
                             f"at most {MAX_POSITIONS:,} (a shorter path or fewer --samples)")
    F = unit_loads(model, path, seg, frac)
    try:
        N_exact, _ = solve_many(model, F)
    except statics.Mechanism:
        from engine.analysis.check import check_structure
        raise InfluenceError(f"the structure is a mechanism ({check_structure(model).message}): "
                             "it has no influence lines")
    res = {"format": FORMAT, "scene": model.name, "rod": rod, "path": list(path_names),
           "positions": [float(p) for p in pos]}
    N_engine, steps = None, 0
    if engine:
        N_engine, steps = engine_forces(model, path, F, N_exact, progress=progress)
        res["values"] = [float(v) for v in N_engine[:, r]]
    res["exact"] = [float(v) for v in N_exact[:, r]]
    if N_engine is not None:
        peak = max(float(np.abs(N_exact[:, r]).max()), 1e-300)
        res["max_error_of_peak"] = float(np.abs(N_engine[:, r] - N_exact[:, r]).max() / peak)
        res["engine_steps"] = steps
    res["_exact_all"], res["_engine_all"] = N_exact, N_engine    # (P, R): every rod's line
    if envelope:
        src = N_engine if N_engine is not None else N_exact
        res["envelope"] = {
            rid: {"max": float(src[:, k].max()), "min": float(src[:, k].min()),
                  "max_exact": float(N_exact[:, k].max()), "min_exact": float(N_exact[:, k].min())}
            for k, rid in enumerate(model.rod_ids)}
    return res


def _pick(sol, quantity, e):
    """(…, R) the quantity of every rod from (stacked) frame solutions: the axial force, the
    moment at end e, or the shear."""
    return sol["N"] if quantity == "axial" else sol["shear"] if quantity == "shear" else sol["moment"][..., e]


def frame_influence(model, r, quantity, e, path, path_names, per_segment, engine, envelope, progress):
    """`influence` on a frame: the frame solve at every sampled position, and the engine's
    static runs beside it (one simulation, re-uploaded per position: the kernels compile once)."""
    from engine.analysis.stiffness_sparse import Mechanism
    from engine.lessons import frame_stages
    model = _unstrained(model)
    pos, seg, frac = sample(model, path, per_segment)
    if engine and len(pos) > MAX_POSITIONS:
        raise InfluenceError(f"--path: {len(pos):,} sampled positions would take as many engine runs; "
                             f"at most {MAX_POSITIONS:,} (a shorter path or fewer --samples)")
    F = np.zeros((len(pos), model.n_particles, 3))
    F[:, :, :2] = unit_loads(model, path, seg, frac)
    sup, rel = frame_stages.support3(model), model.beams.release
    try:
        sols = [frame_stages.exact(model, sup, rel, f) for f in F]
    except Mechanism:
        from engine.analysis.check import check_structure
        raise InfluenceError(f"the structure is a mechanism ({check_structure(model).message}): "
                             "it has no influence lines")
    stack = lambda key, ss: np.array([s[key] for s in ss])
    ex = {k: stack(k, sols) for k in ("N", "moment", "shear")}
    Q_exact = _pick(ex, quantity, e)
    res = {"format": FORMAT, "scene": model.name, "rod": model.rod_ids[r], "path": list(path_names)}
    if quantity != "axial":
        res["quantity"] = quantity
        if e is not None:
            res["end"] = ENDS[e]
        res["unit"] = UNITS[quantity]
    res["positions"] = [float(p) for p in pos]
    Q_engine, steps = None, 0
    if engine:
        eng = {"N": np.zeros((len(F), model.n_rods)), "moment": np.zeros((len(F), model.n_rods, 2)),
               "shear": np.zeros((len(F), model.n_rods))}
        sim = None
        free = ~sup
        for p in range(len(F)):
            if np.any(F[p][free]):          # else the load goes straight into a support: 0
                out = frame_stages.run_stage(model, sup, rel, F[p], InfluenceError, "an engine run",
                                             reuse=sim, lin=sols[p])
                sim = out["sim"]
                for k in eng:
                    eng[k][p] = out[k]
                steps += out["steps"]
            if progress:
                progress(p + 1, len(F))
        Q_engine = _pick(eng, quantity, e)
        res["values"] = [float(v) for v in Q_engine[:, r]]
    res["exact"] = [float(v) for v in Q_exact[:, r]]
    if Q_engine is not None:
        peak = max(float(np.abs(Q_exact[:, r]).max()), 1e-300)
        res["max_error_of_peak"] = float(np.abs(Q_engine[:, r] - Q_exact[:, r]).max() / peak)
        res["engine_steps"] = steps
    res["_exact_all"], res["_engine_all"] = Q_exact, Q_engine    # (P, R): every rod's line
    if envelope:     # the same quantity (a moment: at the same end) of every rod that has it
        src = Q_engine if Q_engine is not None else Q_exact
        has = model.beams.is_beam if quantity != "axial" else np.ones(model.n_rods, bool)
        res["envelope"] = {
            rid: {"max": float(src[:, k].max()), "min": float(src[:, k].min()),
                  "max_exact": float(Q_exact[:, k].max()), "min_exact": float(Q_exact[:, k].min())}
            for k, rid in enumerate(model.rod_ids) if has[k]}
    return res


def public(result: dict) -> dict:
    """The JSON-serialisable part (docs/files.md)."""
    return {k: v for k, v in result.items() if not k.startswith("_")}
