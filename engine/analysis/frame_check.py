"""The structure check of a plane frame (see docs/frames.md): degree of static indeterminacy and
the mechanisms, counting the rotations of the particles that beams rigidly join.

Compatibility: a beam has three deformations — elongation e·(u_b − u_a) and its end rotations
relative to the chord, β = θ − n·(u_b − u_a)/L at each end — except at a released end (or a
plastic hinge: `hinges`), whose β is no constraint; a truss rod has its elongation only. A
joint's rotation is a degree of freedom where some beam end is rigidly joined to it. The
mechanisms are the null space of this compatibility matrix B on the free components (rotations
scaled by the structure's size ℓ, so that every column is a length); the count is
3·(beams) + (truss rods) + r − (2j + j_θ) − (released ends), r the restrained components
(rz only where the joint turns), j_θ the joints that turn. Where every beam end at a joint is
released the joint is a pin and has no rotation to count: there the count is the textbook
"n − 1 releases for n members", and elsewhere the count 3·beams + rods + r − 3j less one per
released end.
"""
from __future__ import annotations

import numpy as np

from engine.analysis.structure import MAX_MODES, TOL, Mechanism, StructureCheck, structure_joints
from engine.model.beams import rotation_dof


def compatibility(model, rods, hinges):
    """(B, dofs): B rows = the rods' deformations, columns = (x, y, ℓθ) of every particle."""
    b = model.beams
    n = model.n_particles
    rel = b.release | hinges
    size = float(np.ptp(model.x0, axis=0).max()) or 1.0
    rows = []
    for r in rods:
        i, j = model.rod_nodes[r]
        d = model.x0[j] - model.x0[i]
        L = float(np.hypot(*d))
        e, nv = d / L, np.array([-d[1], d[0]]) / L
        row = np.zeros(3 * n)
        row[3 * i:3 * i + 2], row[3 * j:3 * j + 2] = -e, e
        rows.append(row)
        if b.is_beam[r]:
            for end, p in ((0, i), (1, j)):
                if rel[r, end]:
                    continue
                row = np.zeros(3 * n)       # L·β = L·θ_p − n·(u_j − u_i)
                row[3 * i:3 * i + 2], row[3 * j:3 * j + 2] = nv, -nv
                row[3 * p + 2] += L / size
                rows.append(row)
    return np.array(rows).reshape(-1, 3 * n), size


def check_frame(model, max_modes=MAX_MODES, rods=None, joints=None, hinges=None) -> StructureCheck:
    """check.check_structure for a model with beams; `hinges` (R, 2) bool: beam ends that turn
    freely besides the releases (plastic hinges in the collapse check). A mechanism's `mode` is
    [ux, uy, θ] per joint, its largest displacement component 1 (θ [rad] per that unit)."""
    b = model.beams
    rods = np.arange(model.n_rods) if rods is None else np.asarray(rods)
    if rods.dtype == bool:
        rods = np.flatnonzero(rods)
    hinges = np.zeros((model.n_rods, 2), bool) if hinges is None else np.asarray(hinges, bool)
    present = np.zeros(model.n_rods, bool)
    present[rods] = True
    jmask = structure_joints(model) if joints is None else np.asarray(joints, bool)
    rel = b.release | hinges
    turn = rotation_dof(model.n_particles, model.rod_nodes, b.is_beam & present, rel) & jmask
    nj, nt = int(jmask.sum()), int(turn.sum())
    sup = np.concatenate([model.support, (b.rz & turn)[:, None]], axis=1)
    r = int(sup[jmask].sum())
    beams_in = b.is_beam & present
    released = int((rel[beams_in]).sum())
    degree = 3 * int(beams_in.sum()) + int((~b.is_beam & present).sum()) + r - (2 * nj + nt) - released
    active = np.zeros((model.n_particles, 3), bool)
    active[jmask, :2] = True
    active[:, 2] = turn
    free = np.flatnonzero((active & ~sup).reshape(-1))
    B, size = compatibility(model, rods, hinges)
    Bf = B[:, free]
    mechs, vectors, count = [], [], 0
    if len(free):
        K = Bf.T @ Bf
        scale = max(float(np.abs(K).sum(axis=1).max()), 1.0)
        w, V = np.linalg.eigh(K)
        zero = w < TOL * scale
        count = int(zero.sum())
        for vec in V[:, zero].T[:max_modes]:
            full = np.zeros(3 * model.n_particles)
            full[free] = vec
            m3 = full.reshape(-1, 3)
            # a largest displacement component of 1 (rotations only: the largest ℓθ of 1)
            top = np.abs(m3[:, :2]).max()
            m3 /= top if top > 1e-9 * np.abs(m3).max() else np.abs(m3).max()
            kind, words = _describe(model, m3, turn, jmask)
            mode = {model.particle_ids[i]: [float(m3[i, 0]), float(m3[i, 1]), float(m3[i, 2] / size)]
                    for i in np.flatnonzero(jmask)}
            mechs.append(Mechanism(kind, words, mode))
            vectors.append(m3[:, :2].copy())
    stable = count == 0
    if stable:
        msg = ("stable, statically determinate" if degree == 0
               else f"stable, statically indeterminate to degree {degree}")
    else:
        what = "; ".join(m.description for m in mechs[:3]) + ("; …" if count > 3 else "")
        msg = f"unstable (3b + m + r - 3j - releases = {degree}): {count} mechanism{'s' if count != 1 else ''}: {what}"
    return StructureCheck(2, nj, len(rods), r, degree, stable, mechs, msg, count=count,
                          free_bodies=int(model.n_particles - nj), vectors=vectors)


def _describe(model, m3, turn, jmask):
    """(kind, words) of a frame mechanism mode (x, y, ℓθ per particle, largest component 1)."""
    ids = model.particle_ids
    u = m3[:, :2]
    amp = np.hypot(u[:, 0], u[:, 1])
    if amp.max() < 1e-6:                         # only rotations: particles spinning alone
        who = [ids[i] for i in np.flatnonzero(np.abs(m3[:, 2]) > 0.05)]
        return "internal", f"node{'s' if len(who) > 1 else ''} {', '.join(who[:6])} can turn without bending a beam"
    # a rigid motion of the whole structure: u = t + ω × (x − c), ℓθ = ℓω where the joint turns
    J = np.flatnonzero(jmask)
    rel = model.x0[J] - model.x0[J].mean(axis=0)
    size = float(np.ptp(model.x0, axis=0).max()) or 1.0
    A = np.zeros((len(J), 3, 3))
    A[:, 0, 0] = A[:, 1, 1] = 1.0
    A[:, 0, 2], A[:, 1, 2] = -rel[:, 1], rel[:, 0]
    A[:, 2, 2] = np.where(turn[J], size, 0.0)
    A, target = A.reshape(-1, 3), m3[J].reshape(-1)
    coef, *_ = np.linalg.lstsq(A, target, rcond=None)
    if np.abs(A @ coef - target).max() < 1e-6:
        from engine.analysis.statics import describe_mode
        return "rigid-body", describe_mode(model, u)
    moving = [ids[i] for i in np.flatnonzero(amp > 0.05 * amp.max())]
    return "internal", f"internal mechanism moving {', '.join(moving[:6])}" + (" …" if len(moving) > 6 else "")
