"""What to draw, from (model, state): a backend-neutral description in pixel coordinates.

`render/` reads the engine's data and never writes it. `Camera` maps world metres to pixels
(y up in the world, down in images); `build_frame` turns a state into a `Frame` of primitives:
geometry (rods, discs, nodes, supports) that any backend rasterises, and overlay items (arrows,
labels, colour bar, title, legend) that `overlay.py` draws with Pillow for every backend.

Colour convention: tension red, compression blue, near zero grey, on a symmetric scale ±F_max;
a yielded rod (its force on a yield limit) is drawn wider with an orange halo, a buckled one (on
its Euler load) with a cyan halo.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TENSION = (214, 39, 40)
COMPRESSION = (31, 75, 214)
NEUTRAL = (190, 190, 190)
YIELD_HALO = (255, 150, 0)
BUCKLE_HALO = (0, 200, 230)
LOAD = (20, 140, 20)
REACTION = (150, 40, 170)
NODE = (25, 25, 25)
GHOST = (215, 215, 215)
DISC_FILL = (120, 170, 220)
UNITS = {"N": 1.0, "kN": 1e3, "MN": 1e6}


def halo_colour(halo):
    """A rod's halo colour by its halo code: 3 buckled (on its Euler load), else yield orange."""
    return BUCKLE_HALO if halo == 3 else YIELD_HALO


def force_colour(f, fmax):
    """Diverging map: grey at 0 → red (tension) / blue (compression) at ±fmax."""
    s = 0.0 if fmax <= 0 else max(-1.0, min(1.0, f / fmax))
    end = TENSION if s > 0 else COMPRESSION
    a = abs(s) ** 0.8
    return tuple(int(round(NEUTRAL[k] + (end[k] - NEUTRAL[k]) * a)) for k in range(3))


_LUT_N = 1024
_LUT = None


def force_colours(F, fmax):
    """force_colour for an array of forces at once, through a 1024-entry table: (R, 3) RGB."""
    global _LUT
    if _LUT is None:
        _LUT = np.array([force_colour(v, 1.0) for v in np.linspace(-1, 1, _LUT_N)], np.uint8)
    if not len(F):
        return np.zeros((0, 3), int)
    s_ = np.clip(np.asarray(F, float) / fmax, -1.0, 1.0) if fmax > 0 else np.zeros(len(F))
    idx = np.rint((s_ + 1.0) * (0.5 * (_LUT_N - 1))).astype(np.intp)
    return _LUT[idx].astype(int)


def colour_table(n=96):
    """(n, 3) colours of the map from −fmax to +fmax (for the GIF palette and the colour bar)."""
    return [force_colour(v, 1.0) for v in np.linspace(-1, 1, n)]


def format_force(f, unit="kN"):
    """Sensible rounding: 3 significant figures, never '-0.0'."""
    v = f / UNITS[unit]
    if abs(v) < 0.05 and unit != "N":
        return "0.0"
    if abs(v) >= 1000:
        return f"{v:+.0f}"
    if abs(v) >= 100:
        return f"{v:+.0f}"
    if abs(v) >= 10:
        return f"{v:+.1f}"
    return f"{v:+.2f}" if abs(v) < 1 else f"{v:+.1f}"


@dataclass
class Camera:
    """World [m] → pixels. `fit` keeps the aspect ratio and leaves room for the colour bar."""
    scale: float        # pixels per metre
    ox: float           # pixel x of world x = 0
    oy: float           # pixel y of world y = 0
    width: int
    height: int

    @classmethod
    def fit(cls, lo, hi, width, height, margins=(50, 60, 120, 60)):
        """margins: left, top, right, bottom [px]."""
        left, top, right, bottom = margins
        span = np.maximum(np.asarray(hi, float) - np.asarray(lo, float), 1e-9)
        aw, ah = max(width - left - right, 10), max(height - top - bottom, 10)
        s = min(aw / span[0], ah / span[1])
        cx, cy = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
        return cls(s, left + aw / 2 - s * cx, top + ah / 2 + s * cy, width, height)

    def px(self, p):
        p = np.asarray(p, float)
        return np.stack([self.ox + self.scale * p[..., 0], self.oy - self.scale * p[..., 1]], axis=-1)


@dataclass
class Frame:
    width: int
    height: int
    ghost: list = field(default_factory=list)     # (p0, p1)
    rods: list = field(default_factory=list)      # (p0, p1, rgb, width_px, halo) halo: 0 none, 1 has yielded (εp ≠ 0), 2 yielding now, 3 buckled now
    discs: list = field(default_factory=list)     # (centre, radius_px, fill_rgb)
    nodes: list = field(default_factory=list)     # (centre, radius_px)
    supports: list = field(default_factory=list)  # (polygon points, rollers: [(centre, r)])
    arrows: list = field(default_factory=list)    # (tail, head, rgb, label, label at head?)
    labels: list = field(default_factory=list)    # (centre, text)
    title: str = ""
    subtitle: str = ""
    legend: str = ""
    colourbar: tuple | None = None                # (fmax [N], unit)
    arrays: dict | None = None                    # vector=True: rods/nodes/ghost as NumPy arrays


@dataclass
class View:
    """Display options (scene `view:` hints, overridden on the command line)."""
    scale: float = 1.0           # displacement magnification
    force_unit: str = "kN"
    labels: bool = True
    ghost: bool = True
    title: str = ""
    width: int = 800
    height: int = 500


def view_bounds(model, extra=()):
    """World box to frame: the structure, walls, and room for arrows."""
    pts = [model.x0]
    if model.walls and model.walls.get("box"):
        b = model.walls["box"]
        pts.append(np.array([[b[0], b[1]], [b[2], b[3]]]))
    for e in extra:
        pts.append(np.asarray(e).reshape(-1, 2))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    r = float(model.radius.max()) if model.n_particles else 0.0
    size = float(max((hi - lo).max(), 1e-3))
    pad = 0.08 * size + r
    return lo - pad, hi + pad


def colour_scale(model, statics_forces=None):
    """F_max for the colour scale: yield forces when every rod has them, else the linear
    solution under the full loads, else (a mechanism, e.g. pendulums) twice the largest load."""
    if model.n_rods == 0:
        return 1.0
    fy = np.maximum(np.where(np.isfinite(model.yield_tension), model.yield_tension, 0),
                    np.where(np.isfinite(model.yield_compression), model.yield_compression, 0))
    cands = [float(fy.max())] if np.all(fy > 0) else []
    if statics_forces is not None and np.abs(statics_forces).max() > 0:
        cands.append(float(np.abs(statics_forces).max()))
    if not cands:
        cands.append(2.0 * model.load_scale())
    return max(max(cands), 1e-9)


def build_frame(model, state, derived, view: View, camera: Camera, fmax: float, t: float,
                effects=(), yielded=None, vector=False, buckled=None) -> Frame:
    """vector=True (large scenes): rods, nodes and the ghost as arrays in `fr.arrays`, no per-rod
    Python objects and no rod labels; supports, arrows and text as usual."""
    W, H = camera.width, camera.height
    fr = Frame(W, H, title=view.title or model.name)
    x0 = model.x0
    xd = x0 + view.scale * (state.x - x0)        # drawn positions: displacements magnified
    P = camera.px(xd)
    rod_px = max(2, int(round(min(W, H) / 110)))
    tri = max(9.0, rod_px * 3.5)
    if vector:
        # dense scenes: line width, dots and supports shrink with the rod length on screen
        med = float(np.median(np.hypot(*(P[model.rod_nodes[:, 1]] - P[model.rod_nodes[:, 0]]).T))) \
            if model.n_rods else 10.0
        rod_px = int(np.clip(round(0.35 * med), 1, rod_px))
        tri = float(np.clip(0.4 * med, 2.0, tri))
        _vector_geometry(fr, model, state, derived, view, camera, fmax, P, rod_px, yielded, med, buckled)
    if model.n_rods and not vector:
        ends = model.rod_nodes
        if view.ghost and view.scale != 1.0:
            G = camera.px(x0)
            fr.ghost = [(G[i], G[j]) for i, j in ends]
        F = derived["rod_force"]
        bk = np.zeros(model.n_rods, bool) if buckled is None else np.asarray(buckled)
        yl = (np.zeros(model.n_rods, bool) if yielded is None else yielded) | bk
        halo = np.where(bk, 3, np.where(yl, 2, np.where(state.eps_p != 0, 1, 0)))
        placed = []
        cols = [tuple(c) for c in force_colours(F, fmax).tolist()]
        for r, (i, j) in enumerate(ends):
            fr.rods.append((P[i], P[j], cols[r], rod_px * (2 if yl[r] else 1), int(halo[r])))
            if view.labels:
                fr.labels.append((_label_spot(P[i], P[j], placed), format_force(F[r], view.force_unit)))
    structural = np.zeros(model.n_particles, bool)
    if model.n_rods:
        structural[model.rod_nodes.ravel()] = True
    if model.n_rods:
        fr.colourbar = (fmax, view.force_unit)
    for i in range(0 if vector else model.n_particles):
        r_px = model.radius[i] * camera.scale
        if model.radius[i] > 0 and r_px >= 1.5:
            fr.discs.append((P[i], r_px, DISC_FILL))
        elif structural[i] or model.radius[i] <= 0:
            fr.nodes.append((P[i], max(3.0, rod_px * 1.2)))
        else:
            fr.discs.append((P[i], 1.5, DISC_FILL))
    # supports: pin (x and y) triangle below; roller (one component) triangle + wheels
    for i in np.flatnonzero(model.support.any(axis=1)):
        c = P[i]
        sx, sy = model.support[i]
        if sy or (sx and sy):
            pts = [(c[0], c[1]), (c[0] - tri, c[1] + 1.6 * tri), (c[0] + tri, c[1] + 1.6 * tri)]
            wheels = [] if sx else [((c[0] - tri * 0.55, c[1] + 1.6 * tri + tri * 0.3), tri * 0.28),
                                    ((c[0] + tri * 0.55, c[1] + 1.6 * tri + tri * 0.3), tri * 0.28)]
        else:  # x only: a roller against a wall on the left
            pts = [(c[0], c[1]), (c[0] - 1.6 * tri, c[1] - tri), (c[0] - 1.6 * tri, c[1] + tri)]
            wheels = [((c[0] - 1.6 * tri - tri * 0.3, c[1] - tri * 0.55), tri * 0.28),
                      ((c[0] - 1.6 * tri - tri * 0.3, c[1] + tri * 0.55), tri * 0.28)]
        fr.supports.append((pts, wheels))
    # loads (tail at the node) and reactions (head at the node), lengths ∝ magnitude
    if "loads" in effects and (model.n_loads or model.n_moving):
        Fext = model.external_force(t, with_gravity=False)
        if model.n_moving:                     # a moving load: one arrow where it is, not its shares
            Fext = Fext - model.moving_force(t)
        _arrows(fr, P, Fext, np.flatnonzero(np.hypot(*Fext.T) > 0), LOAD, view, tail_at_node=True)
        _moving_arrows(fr, model, P, t, view)
    if model.support.any() and model.n_rods:
        R = np.where(model.support, derived["reaction"], 0.0)
        mag = np.hypot(*R.T)
        # round-off reactions (a self-equilibrated load) are not drawn
        scale = max(mag.max(), model.load_scale(t) if model.n_loads or model.n_moving else 0.0, 1e-300)
        _arrows(fr, P, R, np.flatnonzero(mag > 1e-3 * scale), REACTION, view, tail_at_node=False)
    fr.subtitle = f"t = {t:.3f} s"
    parts = []
    if model.n_rods:
        parts.append("red = tension, blue = compression, orange halo = yielding (thin: has yielded)"
                     + (", cyan halo = buckled" if model.buckling_governs.any() else ""))
        parts.append("green = loads, purple = reactions")
    if view.scale != 1.0:
        parts.append(f"displacements x {view.scale:g}")
    fr.legend = "; ".join(parts)
    return fr


def _vector_geometry(fr, model, state, derived, view, camera, fmax, P, rod_px, yielded, med, buckled=None):
    ends = model.rod_nodes
    ghost = view.ghost and view.scale != 1.0 and model.n_rods
    G = camera.px(model.x0) if ghost else None
    bk = np.zeros(model.n_rods, bool) if buckled is None else np.asarray(buckled)
    yl = (np.zeros(model.n_rods, bool) if yielded is None else np.asarray(yielded)) | bk
    halo = np.where(bk, 3, np.where(yl, 2, np.where(state.eps_p != 0, 1, 0))) if model.n_rods else np.zeros(0, int)
    r_px = model.radius * camera.scale
    disc = (model.radius > 0) & (r_px >= 1.5)
    node_r = 0.0 if med < 6 else min(max(1.5, rod_px * 0.8), 0.25 * med)   # no node dots when dense
    dot_r = np.where(disc, r_px, node_r)
    dot_col = np.where(disc[:, None], np.array(DISC_FILL), np.array(NODE))
    fr.arrays = {"p0": P[ends[:, 0]], "p1": P[ends[:, 1]],
                 "colour": force_colours(derived["rod_force"], fmax) if model.n_rods else np.zeros((0, 3), int),
                 "width": np.where(yl, 2 * rod_px, rod_px), "halo": halo,
                 "ghost0": G[ends[:, 0]] if ghost else np.zeros((0, 2)),
                 "ghost1": G[ends[:, 1]] if ghost else np.zeros((0, 2)),
                 "dots_c": P[dot_r > 0], "dots_r": dot_r[dot_r > 0], "dots_col": dot_col[dot_r > 0]}


def _moving_arrows(fr, model, P, t, view):
    """Each moving load on its path: an arrow from the point it has reached on the drawn
    segment (a fraction w from a to b)."""
    for m in range(model.n_moving):
        at = model.moving_position(m, t)
        if at is not None:
            a, b, w = at
            F = model.move_force[m] * model.moving_factor(t)[m]
            if np.hypot(*F) > 0:
                _arrows(fr, (P[a] + w * (P[b] - P[a]))[None, :], F[None, :], [0], LOAD, view, True)


def _arrows(fr, P, F, idx, rgb, view, tail_at_node):
    if not len(idx):
        return
    mag = np.hypot(*F[idx].T)
    big = mag.max()
    unit = view.force_unit
    for k, i in enumerate(idx):
        length = 28 + 42 * (mag[k] / big)
        d = np.array([F[i, 0], -F[i, 1]]) / mag[k]    # image y down
        if tail_at_node:
            tail, head = P[i], P[i] + d * length
        else:
            tail, head = P[i] - d * length, P[i]
        val = mag[k] / UNITS[unit]
        txt = f"{val:.3g} {unit}"
        fr.arrows.append((tail, head, rgb, txt, tail_at_node))


def _label_spot(p0, p1, placed, box=(58.0, 22.0)):
    """The rod's midpoint, or a point further along it when another label's box sits there."""
    for f in (0.5, 0.32, 0.68, 0.22, 0.78):
        c = p0 + f * (p1 - p0)
        if all(abs(c[0] - q[0]) >= box[0] or abs(c[1] - q[1]) >= box[1] for q in placed):
            break
    placed.append(c)
    return c
