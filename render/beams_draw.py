"""Frames in the pictures: beams drawn as the cubic their end rotations give, the bending moment
diagram on the tension side with its end values, plastic hinges as circles (see docs/frames.md).

All of it goes into the Frame's existing primitives (rod segments, discs, rod-label requests),
so every backend that draws a Frame draws frames too. Reads the model and state, writes nothing.
render/frame.py calls it (and hands it its number format): this module imports nothing of it.
"""
from __future__ import annotations

import numpy as np

from engine.model.beams import end_rotations, released_end_slope

SEGMENTS = 16                 # straight pieces per drawn beam and per diagram
DIAGRAM = (176, 96, 16)       # the bending moment diagram's colour (brown-orange)
HINGE_FILL = (255, 255, 255)
DIAGRAM_DEPTH = 0.12          # the largest moment is drawn this fraction of the structure's size deep
_SCALE = {}                   # id(model) → the moment that maps to DIAGRAM_DEPTH (one per model)


def moment_scale(model) -> float:
    """The moment [N m] drawn DIAGRAM_DEPTH × the structure's size deep: the largest end moment
    of the linear solution under the full loads, or the largest plastic moment if smaller —
    the same for every frame of an animation."""
    key = id(model)
    if key not in _SCALE:
        b = model.beams
        top = 0.0
        try:
            from engine.analysis.frame_statics import solve
            top = float(np.abs(solve(model)["moment"]).max())
        except Exception:                       # a mechanism: no linear answer
            top = 0.0
        mp = b.plastic_moment[b.is_beam & np.isfinite(b.plastic_moment)]
        if len(mp):
            top = min(top, float(mp.max())) if top > 0 else float(mp.max())
        _SCALE[key] = top if top > 0 else 1.0
    return _SCALE[key]


def share_moment_scale(models, moment=None):
    """Draw the moment diagrams of several models (the force method's stages) to one depth: the
    largest of their own scales, or `moment` [N m] when given. Returns that moment."""
    top = float(moment) if moment else max(moment_scale(m) for m in models)
    for m in models:
        _SCALE[id(m)] = top
    return top


def add_beams(fr, model, state, derived, view, camera, rod_px, format_force):
    """Replace each beam's straight segment in fr.rods by its deformed curve; add the moment
    diagram, its end values (label requests, first in line; `format_force(value [N], unit)`
    writes them) and the hinges."""
    b = model.beams
    beams = np.flatnonzero(b.is_beam)
    if not len(beams) or len(fr.rods) != model.n_rods:
        return
    x0 = model.x0
    xd = x0 + view.scale * (state.x - x0)          # drawn positions, as build_frame's
    theta = state.rot["theta"] if state.rot is not None else np.zeros(model.n_particles)
    M = derived.get("moment", np.zeros((model.n_rods, 2)))
    hinge = derived.get("hinge", np.zeros((model.n_rods, 2), bool))
    size = float(np.ptp(x0, axis=0).max()) or 1.0
    depth = DIAGRAM_DEPTH * size / moment_scale(model)
    s = np.linspace(0.0, 1.0, SEGMENTS + 1)
    rods = list(fr.rods)
    labels = []
    unit = view.force_unit
    joint = member_ends(model)
    corner = member_ends(model, supports=False)
    peak = _peaks(model, M)
    said = set()
    ends = end_rotations(x0, state.x, theta, model.rod_nodes)     # β = θ − ψ, the kernels' rule
    curves, sides = {}, {}        # each beam's curve (screen px), its diagram's side at the ends
    for r in beams:
        i, j = model.rod_nodes[r]
        # the curve bends by the elastic end rotations; a plastic hinge's rotation is a kink at
        # the end, between this curve and its neighbour
        bp = state.rot["beta_p"][r] if state.rot is not None else (0.0, 0.0)
        beta = [float(ends[r, 0] - bp[0]), float(ends[r, 1] - bp[1])]
        k_r = b.EI[r] / model.rest_length[r]
        if b.release[r, 0] or not _turns(model, i):
            beta[0] = _free_end(beta, 0, b.release[r], M[r, 0], k_r)
        if b.release[r, 1] or not _turns(model, j):
            beta[1] = _free_end(beta, 1, b.release[r], M[r, 1], k_r)
        a, c = xd[i], xd[j]
        dd = c - a
        Ld = float(np.hypot(*dd))
        e = dd / Ld
        n = np.array([-e[1], e[0]])
        ba, bb = view.scale * beta[0], view.scale * beta[1]
        w = Ld * (ba * s * (1 - s) ** 2 - bb * s ** 2 * (1 - s))      # Hermite, end slopes β
        curve = camera.px(a[None] + s[:, None] * dd[None] + w[:, None] * n[None])
        curves[r] = curve
        p0, p1, rgb, width, halo = rods[r]
        rods[r] = (curve[0], curve[1], rgb, width, halo)
        rods += [(curve[k], curve[k + 1], rgb, width, halo) for k in range(1, SEGMENTS)]
        # the moment diagram: sagging m(s) = −M_a(1 − s) + M_b·s, drawn on the tension side
        # (sagging: below the chord, −n)
        m = -M[r, 0] * (1 - s) + M[r, 1] * s
        base = a[None] + s[:, None] * dd[None]
        dia = camera.px(base - (depth * m)[:, None] * n[None])
        on = camera.px(base)
        thin = max(1, rod_px // 2)
        rods += [(dia[k], dia[k + 1], DIAGRAM, thin, 0) for k in range(SEGMENTS)]
        for k, p in ((0, i), (SEGMENTS, j)):
            if abs(m[k]) <= 1e-3 * moment_scale(model) or not (joint[p] or peak[r, k // SEGMENTS]):
                continue                      # inside a member the diagram runs on: no tick, no value
            if corner[p] or peak[r, k // SEGMENTS]:          # the ordinate at ends, peaks, jumps
                rods.append((on[k], dia[k], DIAGRAM, thin, 0))
            if not corner[p] and (p, round(m[k], 6)) in said:
                continue                      # the same value across a support inside a member
            said.add((p, round(m[k], 6)))
            # the value as a magnitude (the side shows the sign), in spots beyond the diagram
            u = dia[k] - on[k]
            u = u / max(float(np.hypot(*u)), 1e-9)
            t = (on[-1] - on[0]) / max(float(np.hypot(*(on[-1] - on[0]))), 1e-9)
            c = dia[k] + 16 * u
            labels.append((c - 130 * t, c + 130 * t,
                           f"{format_force(abs(m[k]), unit).lstrip('+')} {unit}·m", 10.0 + abs(m[k])))
        sides[r] = (dia[0] - on[0], dia[-1] - on[-1])
        for e_, k in ((0, 0), (1, SEGMENTS)):
            if hinge[r, e_] or b.release[r, e_]:
                # beside the particle's dot, which is drawn over the discs (at a quarter of the
                # first piece the circle hid under it): its radius off the dot's edge, along the
                # curve, at most a quarter of the beam
                rh = max(3.0, 1.6 * rod_px)
                along = min(max(3.0, 1.2 * rod_px) + rh + 1.0, 0.25 * _length(curve))
                fr.discs.append((_along(curve if k == 0 else curve[::-1], along), rh, HINGE_FILL))
    _moment_arcs(fr, model, derived, camera, rods, labels, rod_px, format_force, unit)
    _moment_pairs(fr, derived.get("moment_pairs", ()), curves, sides, rods, labels, rod_px, format_force, unit)
    fr.rods = rods
    labels.sort(key=lambda q: -q[3])
    # a beam's axial force label only where it carries one (a beam's "0.0" is noise)
    P = camera.px(xd)
    ends = {(tuple(np.round(P[i], 6)), tuple(np.round(P[j], 6))) for i, j in model.rod_nodes[beams]}
    fr.rod_labels[:] = labels + [q for q in fr.rod_labels if not (
        q[2] == "0.0" and (tuple(np.round(q[0], 6)), tuple(np.round(q[1], 6))) in ends)]
    fr.n_rods = 0       # (the overlay's "labels on k of n rods" note counts axial labels only)
    fr.notes.append("brown: bending moments, drawn on the tension side; open circles: hinges")


REACTION_ARC = (150, 40, 170)  # the reactions' purple (render/frame.py's REACTION)
LOAD_ARC = (20, 140, 20)       # the loads' green (render/frame.py's LOAD)


def _moment_arcs(fr, model, derived, camera, rods, labels, rod_px, format_force, unit):
    """Reaction moments of rz supports (and moment loads, green) as arcs of 3/4 turn around the
    particle with an arrowhead: counter-clockwise for a positive moment. A moment load's value
    is written beside it; a reaction moment's is the diagram's value at the support."""
    b = model.beams
    P = camera.px(model.x0)
    rm = derived.get("reaction_moment")
    items = []
    if rm is not None:
        items += [(i, float(rm[i]), REACTION_ARC) for i in np.flatnonzero(b.rz) if abs(rm[i]) > 1e-3 * moment_scale(model)]
    if model.n_loads:
        M = b.external_moment(model, np.inf)
        items += [(i, float(M[i]), LOAD_ARC) for i in np.flatnonzero(M != 0)]
    R = max(14.0, 6.0 * rod_px)
    w = max(2, rod_px // 2 + 1)
    for i, mval, rgb in items:
        c = P[i]
        pts = _arc(rods, c, R, np.linspace(0.25 * np.pi, 1.75 * np.pi, 19) * np.sign(mval), rgb, w, 0.5 * R)
        if rgb != LOAD_ARC:
            continue
        out = (pts[9] - c) / R
        labels.append((c + (R + 14) * out, c + (R + 44) * out,
                       f"{format_force(abs(mval), unit).lstrip('+')} {unit}·m", 20.0 + abs(mval)))


def _moment_pairs(fr, pairs, curves, sides, rods, labels, rod_px, format_force, unit):
    """A pair of moments across a hinge (the force method's unit action × X on a frame,
    `derived["moment_pairs"]`: (beam, end, M [N m]) — M counter-clockwise on the beam's end,
    −M on its joint): two green arcs about the joint, the one over the beam turning counter-
    clockwise for M > 0, the one over the joint's side the other way, and |M| once, on the side
    away from the diagram (whose own value there is the same moment)."""
    r0 = max(14.0, 6.0 * rod_px)                 # the moment arcs' radius (above)
    R = 1.5 * r0                                 # outside a support's reaction arc there
    w = max(2, rod_px // 2 + 1)
    for r, e, mval in pairs:
        curve = curves[r]
        h, nxt = (curve[0], curve[1]) if e == 0 else (curve[-1], curve[-2])
        u = (nxt - h) / max(float(np.hypot(*(nxt - h))), 1e-9)
        phi = float(np.arctan2(-u[1], u[0]))         # into the beam, as a screen angle (y down)
        sweep = np.linspace(-0.3 * np.pi, 0.3 * np.pi, 9) * np.sign(mval)
        for a in (phi + sweep, phi + np.pi - sweep):
            pts = _arc(rods, h, R, a, LOAD_ARC, w, 0.5 * r0)
            # the labels keep off the arcs (the diagram's values at a knee covered them)
            fr.keep_clear.append((np.concatenate([pts, rods[-2][1][None], rods[-1][1][None]]), w + 2.0))
        side = sides[r][e]
        if float(np.hypot(*side)) > 1.0:
            out = -side / float(np.hypot(*side))
        else:                                        # no diagram there: up the screen
            out = np.array([u[1], -u[0]]) if u[0] >= 0 else np.array([-u[1], u[0]])
        labels.append((h + (R + 14) * out, h + (R + 44) * out,
                       f"{format_force(abs(mval), unit).lstrip('+')} {unit}·m", 20.0 + abs(mval)))


def _length(pts):
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def _along(pts, d):
    """The point d px along the polyline pts from its first point."""
    seg = np.hypot(*np.diff(pts, axis=0).T)
    k = int(np.searchsorted(np.cumsum(seg), d))
    if k >= len(seg):
        return pts[-1]
    t = (d - (np.cumsum(seg)[k] - seg[k])) / max(float(seg[k]), 1e-9)
    return pts[k] + t * (pts[k + 1] - pts[k])


def _arc(rods, c, R, a, rgb, w, head):
    """Segments of an arc about c (screen px) through the screen angles a (radians, y down),
    with an arrowhead `head` px long at its last point; returns the arc's points."""
    pts = c[None] + R * np.stack([np.cos(a), -np.sin(a)], axis=1)
    rods += [(pts[k], pts[k + 1], rgb, w, 0) for k in range(len(pts) - 1)]
    tip, prev = pts[-1], pts[-2]
    u = (tip - prev) / max(float(np.hypot(*(tip - prev))), 1e-9)
    n = np.array([-u[1], u[0]])
    rods += [(tip, tip - head * u + 0.5 * head * n, rgb, w, 0), (tip, tip - head * u - 0.5 * head * n, rgb, w, 0)]
    return pts


def member_ends(model, supports=True):
    """(N,) bool: particles where a member ends — not exactly two beams meeting in line (a
    continuation inside one member), or (`supports`) supported, or with a release there."""
    b = model.beams
    n = model.n_particles
    out = (model.support.any(axis=1) | b.rz) if supports else np.zeros(n, bool)
    deg = np.zeros(n, int)
    dirs = [[] for _ in range(n)]
    for r in np.flatnonzero(b.is_beam):
        i, j = model.rod_nodes[r]
        d = model.x0[j] - model.x0[i]
        d = d / np.hypot(*d)
        deg[i] += 1
        deg[j] += 1
        dirs[i].append(d)
        dirs[j].append(-d)
        out[i] |= b.release[r, 0]
        out[j] |= b.release[r, 1]
    for p in range(n):
        if deg[p] != 2 or abs(float(np.dot(dirs[p][0], dirs[p][1])) + 1.0) > 1e-6:
            out[p] |= deg[p] > 0
    for r in np.flatnonzero(~b.is_beam):      # a truss rod meeting the beam there
        out[model.rod_nodes[r]] = True
    return out


def _peaks(model, M):
    """(R, 2) bool: beam ends inside a member where the moment is a local extreme (the value
    under a point load): the sagging moment there at least (or at most) that at both
    neighbouring nodes along the member."""
    b = model.beams
    out = np.zeros((model.n_rods, 2), bool)
    sag = np.stack([-M[:, 0], M[:, 1]], axis=1)         # the sagging moment at each end
    at = {}
    for r in np.flatnonzero(b.is_beam):
        for e in (0, 1):
            at.setdefault(int(model.rod_nodes[r, e]), []).append((r, e))
    for p, ends in at.items():
        if len(ends) != 2:
            continue
        here = sag[ends[0]]
        if not np.isclose(here, sag[ends[1]], rtol=1e-6, atol=1e-9 * moment_scale(model)):
            out[ends[0]] = out[ends[1]] = True    # a jump (a moment load): both sides' values
            continue
        far = [sag[r, 1 - e] for r, e in ends]
        if here != 0 and (all(here >= f for f in far) or all(here <= f for f in far)):
            out[ends[0]] = True               # one value per node: the first beam's end
    return out


def clamp_glyph(c, tri, support):
    """A support that also holds the rotation: a block under the node (fixed), or beside it
    when only x is held with rz; a sliding clamp (y and rz) keeps the roller's wheels."""
    x, y = float(c[0]), float(c[1])
    if not support[1]:                                   # x (and rz): a block on the left
        pts = [(x, y - 1.3 * tri), (x, y + 1.3 * tri), (x - 0.9 * tri, y + 1.3 * tri), (x - 0.9 * tri, y - 1.3 * tri)]
        return pts, []
    pts = [(x - 1.3 * tri, y), (x + 1.3 * tri, y), (x + 1.3 * tri, y + 0.9 * tri), (x - 1.3 * tri, y + 0.9 * tri)]
    wheels = [] if support[0] else [((x - 0.7 * tri, y + 1.2 * tri), 0.28 * tri), ((x + 0.7 * tri, y + 1.2 * tri), 0.28 * tri)]
    return pts, wheels


def _turns(model, i):
    return bool(model.beams.rotation_dof(model)[i])


def _free_end(beta, end, release, moment, k):
    """A released end's slope relative to the chord: the beam's law with that end's moment
    (engine/model/beams.released_end_slope: −β_other/2 at a hinge, where it is zero; the force
    method's pair across a hinge gives it one), or 0 when both ends are free."""
    return 0.0 if release.all() else released_end_slope(beta[1 - end], moment, k)


__all__ = ["add_beams", "clamp_glyph", "moment_scale"]
