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
WALL = (110, 110, 110)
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
class Layout:
    """Reserved regions of a frame [px, (x0, y0, x1, y1)], so nothing overlaps: the title band on
    top (title centred, time at its left), the legend band at the bottom, the colour bar on the
    right, the drawing in the rest. Text sizes follow the frame size (`text_px`)."""
    width: int
    height: int
    text_px: int
    title: tuple
    legend: tuple
    colourbar: tuple | None
    drawing: tuple

    @classmethod
    def of(cls, width, height, colourbar=True, legend_lines=1):
        s = text_size(width, height)
        top = int(round(s * 2.4))
        bottom = int(round(s * 1.45 * max(legend_lines, 0) + (s * 0.5 if legend_lines else 0)))
        bar_w = int(round(s * 7.0)) if colourbar else 0
        return cls(width, height, s, (0, 0, width, top), (0, height - bottom, width, height),
                   (width - bar_w, top, width, height - bottom) if colourbar else None,
                   (0, top, width - bar_w, height - bottom))


def text_size(width, height):
    """Label text height [px] for a frame of this size."""
    return max(11, int(round(min(width, height) / 36)))


@dataclass
class Camera:
    """World [m] → pixels. `fit` keeps the aspect ratio inside a drawing rectangle."""
    scale: float        # pixels per metre
    ox: float           # pixel x of world x = 0
    oy: float           # pixel y of world y = 0
    width: int
    height: int

    @classmethod
    def fit(cls, lo, hi, width, height, margins=(50, 60, 120, 60), rect=None, pad_px=0.0):
        """margins: left, top, right, bottom [px]; or rect (x0, y0, x1, y1) with pad_px inside it."""
        if rect is not None:
            x0, y0, x1, y1 = rect
            margins = (x0 + pad_px, y0 + pad_px, width - x1 + pad_px, height - y1 + pad_px)
        left, top, right, bottom = margins
        span = np.maximum(np.asarray(hi, float) - np.asarray(lo, float), 1e-9)
        aw, ah = max(width - left - right, 10), max(height - top - bottom, 10)
        s = min(aw / span[0], ah / span[1])
        cx, cy = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
        return cls(s, left + aw / 2 - s * cx, top + ah / 2 + s * cy, width, height)

    def px(self, p):
        p = np.asarray(p, float)
        return np.stack([self.ox + self.scale * p[..., 0], self.oy - self.scale * p[..., 1]], axis=-1)


ARROW_ROOM = 100.0  # px kept free around the structure inside the drawing for arrows and their values


def fit_camera(model, view, drawn=(), layout=None, arrows=True, reach=None):
    """The camera for a whole animation: the undeformed structure, the walls, and every drawn
    configuration in `drawn` (arrays (N, 2) already magnified by the display scale), inside the
    layout's drawing region with room for the arrows: ARROW_ROOM px on every side, or that times
    `reach` = (across, up/down), e.g. arrow_reach(model)."""
    layout = layout or Layout.of(view.width, view.height, colourbar=model.n_rods > 0,
                                 legend_lines=legend_lines(view.width, view.height))
    lo, hi = view_bounds(model, drawn)
    x0, y0, x1, y1 = layout.drawing
    if arrows and (model.n_loads or model.support.any() or model.v0.any()):
        cx, cy = (1.0, 1.0) if reach is None else reach
        px, py = ARROW_ROOM * cx, ARROW_ROOM * cy
    else:
        px = py = 12.0
    px, py = min(px, 0.2 * (x1 - x0)), min(py, 0.2 * (y1 - y0))
    return Camera.fit(lo, hi, view.width, view.height,
                      margins=(x0 + px, y0 + py, view.width - x1 + px, view.height - y1 + py))


ARROW_TEXT_ROOM = 0.4     # × ARROW_ROOM kept beside the structure for an arrow's value text


def arrow_reach(model):
    """(x, y) ∈ [ARROW_TEXT_ROOM, 1]: how far the arrows may reach out of the structure across
    and up/down, as a fraction of ARROW_ROOM: the largest |cos| / |sin| of the loads' directions
    and of the reactions' (the linear solution's, at the history's key times), 1 for a moving
    disc or when the reactions are unknown (a mechanism, a large model). A truss under vertical
    loads on vertical reactions keeps only text room at its sides, not an arrow's length; a box of
    more than VELOCITY_MAX_DISCS moving discs (no velocity arrows) keeps 12 px."""
    if model.x0.shape[1] != 2:
        return 1.0, 1.0
    if model.v0.any():
        free = (model.radius > 0) & ~structural_mask(model)
        if 0 < free.sum() <= VELOCITY_MAX_DISCS:
            return 1.0, 1.0                     # velocity arrows, any direction
        if not (model.n_loads or model.support.any()):
            return 0.12, 0.12                   # a gas of discs: no arrows at all
    from .scale import history_loads, linear_envelope
    vecs = [model.load_force.reshape(-1, 2)] if model.n_loads else []
    if getattr(model, "n_moving", 0):
        vecs.append(model.move_force.reshape(-1, 2))
    if model.support.any() and model.n_rods:
        env = linear_envelope(model)
        if env is None:
            return 1.0, 1.0
        a, b = model.rod_nodes[:, 0], model.rod_nodes[:, 1]
        d = model.x0[b] - model.x0[a]
        e = d / np.hypot(d[:, 0], d[:, 1])[:, None]
        sup = model.support.any(axis=1)
        for F, N in zip(history_loads(model), env["N"]):
            f = np.zeros_like(model.x0)
            np.add.at(f, a, N[:, None] * e)
            np.add.at(f, b, -N[:, None] * e)
            R = np.where(model.support, -(F + f), 0.0)[sup]
            vecs.append(R)
    if not vecs:
        return 1.0, 1.0
    V = np.concatenate(vecs)
    mag = np.hypot(V[:, 0], V[:, 1])
    big = mag.max() if len(mag) else 0.0
    V = V[mag > 1e-3 * big] if big > 0 else V[:0]
    if not len(V):
        return ARROW_TEXT_ROOM, ARROW_TEXT_ROOM
    u = np.abs(V) / np.hypot(V[:, 0], V[:, 1])[:, None]
    return (float(max(ARROW_TEXT_ROOM, u[:, 0].max())), float(max(ARROW_TEXT_ROOM, u[:, 1].max())))


def structural_mask(model):
    """(N,) bool: the particles joined by rods (the structure). The others are free bodies."""
    on = np.zeros(model.n_particles, bool)
    if model.n_rods:
        on[np.asarray(model.rod_nodes).ravel()] = True
    return on


def drawn_positions(model, x, scale, mask=None):
    """Where particles are drawn (the one rule of every picture, see docs/pictures.md): the
    structure's particles at their rest position plus `scale` × their displacement; free bodies
    (particles no rod joins: a ball, a disc) at their true positions."""
    x = np.asarray(x, float)
    if scale == 1.0:
        return x.copy()
    on = structural_mask(model) if mask is None else mask
    out = x.copy()
    out[on] = model.x0[on] + scale * (x[on] - model.x0[on])
    return out


def model_position(model, i, p, scale):
    """The model position of particle i drawn at p (drawn_positions inverted: a drag in a window)."""
    if scale == 1.0 or not structural_mask(model)[i]:
        return np.asarray(p, float)
    return model.x0[i] + (np.asarray(p, float) - model.x0[i]) / scale


def can_touch(model):
    """Whether a free body could touch the structure (free discs and structural particles with a
    radius both exist): only then does contact_scale have anything to check."""
    on = structural_mask(model)
    return bool((~on & (model.radius > 0)).any() and (on & (model.radius > 0)).any())


def live_contact_scale(model, scale, x):
    """A live picture (the window), frame by frame: the display scale lowered as contact_scale
    says once a free body touches the structure in the state x; (scale, message or "")."""
    if scale <= 1.0 or not can_touch(model):
        return scale, ""
    c, touched = contact_scale(model, scale, [np.asarray(x, float) - model.x0])
    if touched and c != scale:
        return c, f"displacement scale set to {c:g} so that the contacts with the structure read true"
    return scale, ""


CONTACT_READABLE = 0.25     # the magnified structure may shift a contact by this × the body's radius


def contact_scale(model, scale, displacements):
    """The largest of scale, scale/2, scale/5, scale/10, … (never below 1) at which a free body
    touching the structure still reads as touching it: where a free disc meets a particle of the
    structure (centres within 1.05 × the sum of the radii) the magnified displacement moves the
    drawn contact point by (scale − 1)·|u|; that stays within CONTACT_READABLE × the disc's radius
    (the true gap there is ~0). Returns (scale, touched): touched False when no free body ever
    touches the structure (the scale is then unchanged)."""
    if scale <= 1.0 or not model.n_rods or not len(displacements):
        return scale, False
    on = structural_mask(model)
    free = np.flatnonzero(~on & (model.radius > 0))
    hard = np.flatnonzero(on & (model.radius > 0))
    if not len(free) or not len(hard):
        return scale, False
    rf, rh = model.radius[free], model.radius[hard]
    reach = 1.05 * (rf[:, None] + rh[None, :])                      # (F, S)
    worst = 0.0                       # largest |u| of a touched particle over its disc's radius
    touched = False
    for u in displacements:
        x = model.x0 + np.asarray(u, float)
        d = np.sqrt(((x[free][:, None, :] - x[hard][None, :, :]) ** 2).sum(axis=2))
        hit = d <= reach
        if hit.any():
            touched = True
            uh = np.sqrt((np.asarray(u, float)[hard] ** 2).sum(axis=1))
            worst = max(worst, float((np.where(hit, uh[None, :], 0.0) / rf[:, None]).max()))
    if not touched:
        return scale, False
    for d in range(0, 12):
        for f in (1.0, 0.5, 0.2):
            c = scale * f / 10 ** d
            if c <= 1.0:
                return 1.0, True
            if (c - 1.0) * worst <= CONTACT_READABLE:
                return c, True
    return 1.0, True


def display_scale(model, scale, displacements):
    """The display scale of a whole animation and what the legend says about it: the scene's
    scale, lowered so that the magnified structure stays in the frame (collapse_scale) and so that
    a free body's contact with the structure stays readable (contact_scale). (scale, note)."""
    on = structural_mask(model)
    U = [np.asarray(u)[on] for u in displacements] if on.any() else []
    s = collapse_scale(model, scale, U) if len(U) else scale
    note = ""
    if s != scale:
        note = f"reduced from × {scale:g} to keep the motion in the frame"
    c, touched = contact_scale(model, s, displacements)
    if touched and c != s:
        note = f"reduced from × {scale:g} so that the contacts with the structure read true"
        s = c
    return s, note


def collapse_scale(model, scale, displacements, limit=3.0):
    """The display-scale policy when the magnified motion would leave the frame (a collapse, a large
    deformation): the largest of scale, scale/2, scale/5, scale/10, … (never below 1, true scale)
    for which no drawn displacement exceeds `limit` × the structure's size. The camera then fits
    every frame; the legend states the scale used. displacements: (K, N, 2) over the animation."""
    if scale <= 1.0 or not len(displacements):
        return scale
    size = float(max(np.ptp(model.x0, axis=0).max(), 1e-9))
    umax = float(np.abs(np.asarray(displacements)).max())
    for d in range(0, 12):
        for f in (1.0, 0.5, 0.2):
            c = scale * f / 10 ** d
            if c <= 1.0:
                return 1.0
            if c * umax <= limit * size:
                return c
    return 1.0


def legend_lines(width, height):
    return 2 if width < 1000 else 1


@dataclass
class Frame:
    width: int
    height: int
    ghost: list = field(default_factory=list)     # (p0, p1)
    rods: list = field(default_factory=list)      # (p0, p1, rgb, width_px, halo) halo: 0 none, 1 has yielded (εp ≠ 0), 2 yielding now, 3 buckled now
    discs: list = field(default_factory=list)     # (centre, radius_px, fill_rgb)
    nodes: list = field(default_factory=list)     # (centre, radius_px)
    supports: list = field(default_factory=list)  # (polygon points, rollers: [(centre, r)])
    walls: list = field(default_factory=list)     # (p0, p1): the scene's walls (box edges, ground line)
    arrows: list = field(default_factory=list)    # (tail, head, rgb, label, label at head?)
    keep_clear: list = field(default_factory=list)  # (points (K, 2), half-width px): strokes no label may cover
    labels: list = field(default_factory=list)    # placed rod labels (centre, text), filled by the overlay
    rod_labels: list = field(default_factory=list)   # requests: (p0, p1, text, priority)
    node_labels: list = field(default_factory=list)  # requests: (centre, text, marker radius, rod directions)
    boxes: list = field(default_factory=list)     # every placed text box (x0, y0, x1, y1, kind), by the overlay
    title: str = ""
    subtitle: str = ""
    legend: str = ""
    colourbar: tuple | None = None                # (fmax [N], unit, yield marks [N] within ±fmax)
    arrays: dict | None = None                    # vector=True: rods/nodes/ghost as NumPy arrays
    layout: Layout | None = None
    notes: list = field(default_factory=list)     # what the frame leaves out, said in the legend
    leaders: list = field(default_factory=list)   # (from, to) thin lines from a rod label to its rod
    n_rods: int = 0                               # rods in the model (for the "labels on k of n" note)
    depth_order: bool = False                     # 3D: rods farthest first, each halo just under its rod, more label spots
    support_slots: list | None = None             # 3D: per support, how many (depth-ordered) rods are drawn before it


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
    node_ids: bool | None = None     # None: drawn when the scene names its nodes and has ≤ 40
    velocities: bool = True          # velocity arrows on moving discs
    selected_rods: tuple = ()        # rod indices whose labels are always tried first
    scale_note: str = ""             # e.g. "reduced from ×100 to keep the collapse in the frame"
    note: str = ""                   # one more legend line (e.g. velocities before and after a collision)
    camera3d: dict | None = None     # a 3D scene's view.camera {azimuth, elevation, distance, orbit}
    description: str = ""            # the scene's description (the web page shows it)
    fps: int = 20                    # frames per second of an animation


def view_bounds(model, extra=()):
    """World box to frame: the structure, walls, and every configuration in `extra`."""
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
    pad = 0.03 * size + r
    return lo - pad, hi + pad


def colour_scale(model, statics_forces=None):
    """Kept for callers of the old name: the one rule, `render.scale.colour_scale_for`."""
    from .scale import colour_scale_for
    return colour_scale_for(model)


def colour_scale_for(model, seen=None, explain=False):
    """F_max [N] for every picture of this model (see render/scale.py for the rule)."""
    from .scale import colour_scale_for as rule
    return rule(model, seen=seen, explain=explain)


def _walls(fr, model, camera):
    """The walls the particles bounce off, where they are (not magnified): the box's four edges,
    the ground as a line across the drawing region."""
    w = model.walls or {}
    if w.get("box"):
        x0, y0, x1, y1 = w["box"]
        c = camera.px(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float))
        fr.walls += [(c[k], c[(k + 1) % 4]) for k in range(4)]
    if w.get("ground") is not None:
        gy = float(camera.oy - camera.scale * w["ground"])
        left, top, right, bottom = fr.layout.drawing
        if top <= gy <= bottom:
            fr.walls.append((np.array([left, gy]), np.array([right, gy])))


def show_node_ids(model, view):
    if view.node_ids is not None:
        return bool(view.node_ids)
    named = not all(pid == f"p{k}" for k, pid in enumerate(model.particle_ids))
    return named and model.n_particles <= 40


def build_frame(model, state, derived, view: View, camera: Camera, fmax: float, t: float,
                effects=(), yielded=None, vector=False, layout=None, buckled=None, norms=None) -> Frame:
    """vector=True (large scenes): rods, nodes and the ghost as arrays in `fr.arrays`, no per-rod
    Python objects; supports, arrows and text as usual. Rod labels are requests (`rod_labels`);
    the overlay places those that fit (render/labels.py). `norms` (a 3D model drawn through its
    projection, render/camera3d.py): the true magnitudes {"loads": (N,), "reactions": (N,),
    "moving": (M,)} [N] for the arrows' values and lengths (the projected vectors are shorter)."""
    W, H = camera.width, camera.height
    fr = Frame(W, H, title=view.title or model.name, n_rods=model.n_rods)
    fr.layout = layout or Layout.of(W, H, colourbar=model.n_rods > 0, legend_lines=legend_lines(W, H))
    x0 = model.x0
    xd = drawn_positions(model, state.x, view.scale)     # the structure magnified, free bodies true
    P = camera.px(xd)
    rod_px = max(2, int(round(min(W, H) / 110)))
    tri = max(9.0, rod_px * 3.5)
    F = derived["rod_force"] if model.n_rods else np.zeros(0)
    bk = np.zeros(model.n_rods, bool) if buckled is None else np.asarray(buckled, bool)
    yl = (np.zeros(model.n_rods, bool) if yielded is None else np.asarray(yielded, bool)) | bk
    med = float(np.median(np.hypot(*(P[model.rod_nodes[:, 1]] - P[model.rod_nodes[:, 0]]).T))) \
        if model.n_rods else 10.0
    # dense scenes: line width, dots and supports shrink with the rod length on screen
    rod_px = int(np.clip(round(0.12 * med), 1, rod_px))
    tri = float(np.clip(0.4 * med, 2.0, tri))
    if vector:
        _vector_geometry(fr, model, state, derived, view, camera, fmax, P, rod_px, yielded, med, buckled)
    if model.n_rods and not vector:
        ends = model.rod_nodes
        if view.ghost and view.scale != 1.0:
            G = camera.px(x0)
            fr.ghost = [(G[i], G[j]) for i, j in ends]
        halo = np.where(bk, 3, np.where(yl, 2, np.where(state.eps_p != 0, 1, 0)))
        cols = [tuple(c) for c in force_colours(F, fmax).tolist()]
        for r, (i, j) in enumerate(ends):
            fr.rods.append((P[i], P[j], cols[r], rod_px * (2 if yl[r] else 1), int(halo[r])))
        _slack_and_removed(fr, model, derived, P, rod_px)
    if model.n_rods and view.labels:
        _label_requests(fr, model, P, F, yl, view)
    if getattr(model, "beams", None) is not None and not vector:     # frames: curves, moments, hinges
        from .beams_draw import add_beams
        add_beams(fr, model, state, derived, view, camera, rod_px, format_force)
    structural = structural_mask(model)
    if model.n_rods:
        from .scale import yield_marks
        fr.colourbar = (fmax, view.force_unit, tuple(yield_marks(model, fmax)))
    node_r = min(max(3.0, rod_px * 1.2), max(1.5, 0.15 * med))
    for i in range(0 if vector else model.n_particles):
        r_px = model.radius[i] * camera.scale
        if model.radius[i] > 0 and r_px >= 1.5:
            fr.discs.append((P[i], r_px, DISC_FILL))
        elif structural[i] or model.radius[i] <= 0:
            fr.nodes.append((P[i], node_r))
        else:
            fr.discs.append((P[i], 1.5, DISC_FILL))
    if show_node_ids(model, view):
        dirs = [[] for _ in range(model.n_particles)]     # screen directions of the rods at a node
        for i, j in model.rod_nodes:
            d = P[j] - P[i]
            n = float(np.hypot(*d))
            if n > 0:
                dirs[i].append(d / n)
                dirs[j].append(-d / n)
        for i in range(model.n_particles):
            r_px = model.radius[i] * camera.scale if model.radius[i] > 0 else node_r
            fr.node_labels.append((P[i], str(model.particle_ids[i]), max(r_px, node_r), dirs[i]))
    # supports: pin (x and y) triangle below; roller (one component) triangle + wheels
    for i in np.flatnonzero(model.support.any(axis=1)):
        c = P[i]
        sx, sy = model.support[i]
        if getattr(model, "beams", None) is not None and model.beams.rz[i]:    # a clamp (rz too)
            from .beams_draw import clamp_glyph
            fr.supports.append(clamp_glyph(c, tri, model.support[i]))
            continue
        if sy or (sx and sy):
            pts = [(c[0], c[1]), (c[0] - tri, c[1] + 1.6 * tri), (c[0] + tri, c[1] + 1.6 * tri)]
            wheels = [] if sx else [((c[0] - tri * 0.55, c[1] + 1.6 * tri + tri * 0.3), tri * 0.28),
                                    ((c[0] + tri * 0.55, c[1] + 1.6 * tri + tri * 0.3), tri * 0.28)]
        else:  # x only: a roller against a wall on the left
            pts = [(c[0], c[1]), (c[0] - 1.6 * tri, c[1] - tri), (c[0] - 1.6 * tri, c[1] + tri)]
            wheels = [((c[0] - 1.6 * tri - tri * 0.3, c[1] - tri * 0.55), tri * 0.28),
                      ((c[0] - 1.6 * tri - tri * 0.3, c[1] + tri * 0.55), tri * 0.28)]
        fr.supports.append((pts, wheels))
    _walls(fr, model, camera)
    # loads and reactions: lengths ∝ magnitude; each drawn on the side of its node that crosses
    # the fewest rods (a reaction pointing along a rod is drawn pulling, not lying on the rod)
    segs = (P[model.rod_nodes[:, 0]], P[model.rod_nodes[:, 1]]) if model.n_rods else None
    if "loads" in effects and (model.n_loads or model.n_moving):
        Fext = model.external_force(t, with_gravity=False)
        if model.n_moving:                     # a moving load: one arrow where it is, not its shares
            Fext = Fext - model.moving_force(t)
        on = np.hypot(*Fext.T) if norms is None else norms["loads"]
        _arrows(fr, P, Fext, np.flatnonzero(on > 0), LOAD, view, segs, tri, fr.layout.drawing,
                values=None if norms is None else norms["loads"])
        _moving_arrows(fr, model, P, t, view, segs, tri, None if norms is None else norms["moving"])
    if model.support.any() and model.n_rods:
        R = np.where(model.support, derived["reaction"], 0.0)
        mag = np.hypot(*R.T) if norms is None else norms["reactions"]
        # round-off reactions (a self-equilibrated load) are not drawn
        scale = max(mag.max(), model.load_scale(t) if model.n_loads or model.n_moving else 0.0, 1e-300)
        _arrows(fr, P, R, np.flatnonzero(mag > 1e-3 * scale), REACTION, view, segs, tri, fr.layout.drawing,
                values=None if norms is None else mag)
    if view.velocities and model.n_particles and 0 < (model.radius > 0).sum() <= VELOCITY_MAX_DISCS:
        _velocity_arrows(fr, model, state, P, camera)
    fr.subtitle = f"t = {t:.3f} s"
    parts = []
    if model.n_rods:
        parts.append("red tension, blue compression, orange halo yielding (thin: has yielded)"
                     + (", cyan halo buckled" if model.buckling_governs.any() else ""))
        if fr.colourbar and fr.colourbar[2]:
            parts.append("orange ticks on the bar yield forces")
        parts.append("green loads, purple reactions")
    if any(a[2] == VELOCITY for a in fr.arrows):
        parts.append("black arrows velocities")
    if view.scale != 1.0:
        parts.append(f"displacements × {view.scale:g}" + (f" ({view.scale_note})" if view.scale_note else ""))
    if view.note:
        parts.insert(0, view.note)
    parts[:0] = fr.notes
    fr.legend = "; ".join(parts)
    return fr


def _slack_and_removed(fr, model, derived, P, rod_px, dash_px=9.0):
    """Cables and member loss (docs/dynamics.md): a rod that an event removed is drawn as a thin
    ghost line; a slack cable (tension only, force exactly 0) as a thin ghost line with grey
    dashes over it (the dashes appended after every rod: fr.rods[r] stays rod r)."""
    removed = np.asarray(derived.get("removed", np.zeros(model.n_rods, bool)), bool)
    slack = model.cables & (np.asarray(derived["rod_force"]) <= 0) & ~removed
    for r in np.flatnonzero(removed | slack):
        p0, p1 = fr.rods[r][0], fr.rods[r][1]
        fr.rods[r] = (p0, p1, GHOST, 1, 0)
        if not slack[r]:
            continue
        d = np.asarray(p1, float) - np.asarray(p0, float)
        n = max(1, int(np.hypot(*d) // (2 * dash_px)))
        for k in range(n):
            a, b = (2 * k + 0.5) / (2 * n), (2 * k + 1.5) / (2 * n)
            fr.rods.append((p0 + a * d, p0 + b * d, SLACK, max(1, rod_px), 0))
    if slack.any():
        fr.notes.append("dashed: slack cable")
    if removed.any():
        fr.notes.append("thin grey: removed rod")


SLACK = (120, 120, 120)
VELOCITY = (40, 40, 40)
ARROWS_MAX = 12     # more reactions than this: only the largest are drawn
VALUES_MAX = 6      # more arrows of a kind than ARROWS_MAX: values on the largest few only
VELOCITY_MAX_DISCS = 30     # above: no velocity arrows (a gas of discs would be a hedgehog)


def _label_requests(fr, model, P, F, yl, view):
    """Rod label requests, most important first: selected, yielded, then by |N| (O(R log R))."""
    pr = np.abs(F) / max(float(np.abs(F).max()), 1e-300)
    pr = pr + 2.0 * yl
    if view.selected_rods:
        sel = np.asarray(view.selected_rods, int)
        pr[sel[(sel >= 0) & (sel < len(pr))]] += 4.0
    # ties (e.g. all zero at t = 0) broken by a fixed scramble of the index, so equal rods are
    # picked across the whole structure rather than along the first row
    scramble = (np.arange(len(pr), dtype=np.uint64) * np.uint64(2654435761)) % np.uint64(2 ** 32)
    order = np.lexsort((scramble, -np.round(pr, 6)))
    cap = max_labels(fr.layout, model.n_rods)
    a, b = model.rod_nodes[:, 0], model.rod_nodes[:, 1]
    for r in order[: 3 * cap]:           # a few spares for labels that find no free spot
        text = format_force(F[r], view.force_unit)
        if model.n_rods > cap and float(text) == 0.0:     # not every rod can have a label: no zeros
            continue
        fr.rod_labels.append((P[a[r]], P[b[r]], text, float(pr[r])))


ALL_LABELS = 40          # every rod labelled up to this many rods on an 800 × 500 frame (more on larger)
SMALL_LABELS = 20        # above this many rods the rod labels use the smaller font (rod_label_px)


def label_all(layout, n_rods):
    """Whether the frame tries to label every rod (beside the rod and on leader lines where the
    rod itself has no room): up to ALL_LABELS rods on an 800 × 500 frame, scaled with the
    drawing's area."""
    x0, y0, x1, y1 = layout.drawing
    ref = Layout.of(800, 500, legend_lines=legend_lines(800, 500)).drawing
    area = (x1 - x0) * (y1 - y0) / max((ref[2] - ref[0]) * (ref[3] - ref[1]), 1)
    return n_rods <= int(ALL_LABELS * area)


def max_labels(layout, n_rods=None):
    """Rod labels a frame tries at most: every rod where label_all says so, else one label box
    per ~9 box areas of drawing (above this a frame is unreadable)."""
    if n_rods is not None and label_all(layout, n_rods):
        return max(4, n_rods)
    x0, y0, x1, y1 = layout.drawing
    box = (3.6 * layout.text_px) * (1.5 * layout.text_px)
    return max(4, int((x1 - x0) * (y1 - y0) / (9.0 * box)))


def rod_label_px(text_px, n_rods):
    """The rod labels' text height [px]: the frame's text size up to SMALL_LABELS rods, then
    smaller (0.8 ×, at least 9 px) so that about 40 fit on an 800 × 500 frame."""
    return text_px if n_rods <= SMALL_LABELS else max(9, int(round(0.8 * text_px)))


def _vector_geometry(fr, model, state, derived, view, camera, fmax, P, rod_px, yielded, med, buckled=None):
    ends = model.rod_nodes
    ghost = view.ghost and view.scale != 1.0 and model.n_rods
    G = camera.px(model.x0) if ghost else None
    bk = np.zeros(model.n_rods, bool) if buckled is None else np.asarray(buckled)
    yl = (np.zeros(model.n_rods, bool) if yielded is None else np.asarray(yielded)) | bk
    halo = np.where(bk, 3, np.where(yl, 2, np.where(state.eps_p != 0, 1, 0))) if model.n_rods else np.zeros(0, int)
    r_px = model.radius * camera.scale
    disc = (model.radius > 0) & (r_px >= 1.5)
    # no node dots when dense (below 30 px a rod's label could not sit between its nodes' dots)
    node_r = 0.0 if med < 30 else min(max(1.5, rod_px * 0.8), 0.25 * med)
    dot_r = np.where(disc, r_px, node_r)
    dot_col = np.where(disc[:, None], np.array(DISC_FILL), np.array(NODE))
    fr.arrays = {"p0": P[ends[:, 0]], "p1": P[ends[:, 1]],
                 "colour": force_colours(derived["rod_force"], fmax) if model.n_rods else np.zeros((0, 3), int),
                 "width": np.where(yl, 2 * rod_px, rod_px), "halo": halo,
                 "ghost0": G[ends[:, 0]] if ghost else np.zeros((0, 2)),
                 "ghost1": G[ends[:, 1]] if ghost else np.zeros((0, 2)),
                 "dots_c": P[dot_r > 0], "dots_r": dot_r[dot_r > 0], "dots_col": dot_col[dot_r > 0]}


def _moving_arrows(fr, model, P, t, view, segs=None, tri=9.0, norms=None):
    """Each moving load on its path: an arrow from the point it has reached on the drawn
    segment (a fraction w from a to b). norms: (M,) true magnitudes (3D, see build_frame)."""
    for m in range(model.n_moving):
        at = model.moving_position(m, t)
        if at is not None:
            a, b, w = at
            fac = model.moving_factor(t)[m]
            F = model.move_force[m] * fac
            true = None if norms is None else np.array([abs(norms[m] * fac)])
            if (np.hypot(*F) if true is None else true[0]) > 0:
                _arrows(fr, (P[a] + w * (P[b] - P[a]))[None, :], F[None, :], [0], LOAD, view, segs, tri,
                        fr.layout.drawing, values=true)


def _crossings(tail, head, segs, node_at_head, rect=None):
    """How badly an arrow sits on the drawing: rod segments within 12 px of it (closer costs more),
    its node end left out, and much more for any part outside the drawing region."""
    L = max(float(np.hypot(*(head - tail))), 1e-9)
    f = np.linspace(0.0, 1.0 - 10.0 / L, 8) if node_at_head else np.linspace(10.0 / L, 1.0, 8)
    pts = tail[None] + f[:, None] * (head - tail)[None]
    cost = 0.0
    if rect is not None:
        out = (pts[:, 0] < rect[0]) | (pts[:, 0] > rect[2]) | (pts[:, 1] < rect[1]) | (pts[:, 1] > rect[3])
        cost += 100.0 * float(out.sum())
    if segs is None or not len(segs[0]):
        return cost
    a, b = segs
    lo, hi = np.minimum(tail, head) - 12, np.maximum(tail, head) + 12
    near = (np.maximum(a, b) >= lo).all(axis=1) & (np.minimum(a, b) <= hi).all(axis=1)
    if not near.any():
        return cost
    a, b = a[near], b[near]
    ab = b - a
    L2 = np.maximum((ab ** 2).sum(axis=1), 1e-12)
    t = np.clip(((pts[:, None, :] - a[None]) * ab[None]).sum(axis=2) / L2[None], 0, 1)
    dist = np.hypot(*(pts[:, None, :] - (a[None] + t[..., None] * ab[None])).transpose(2, 0, 1))
    return cost + float(np.clip(12.0 - dist, 0, None).sum() / 12.0)


def _arrows(fr, P, F, idx, rgb, view, segs=None, tri=9.0, rect=None, values=None):
    """Arrows of the forces F at the nodes idx. Two ways to draw the same force: pushing (head at
    the node) or pulling (tail at the node, or just past a support's symbol); the one that covers
    fewer rods wins, pushing on a tie for reactions, pulling for loads (the usual lecture picture).
    values: (N,) true magnitudes when F is a projection (3D): they give the value shown and the
    length, foreshortened by the projection (never below a third)."""
    if not len(idx):
        return
    idx = np.asarray(idx)
    proj = np.hypot(*F[idx].T)
    mag = proj if values is None else np.asarray(values, float)[idx]
    order = np.argsort(-mag, kind="stable")
    if rgb == REACTION and len(idx) > ARROWS_MAX:        # a long row of supports: the largest only
        fr.notes.append(f"reactions: the {ARROWS_MAX} largest of {len(idx)}")
        keep = np.sort(order[:ARROWS_MAX])
        idx, mag, proj = idx[keep], mag[keep], proj[keep]
        order = np.argsort(-mag, kind="stable")
    valued = set(order[:VALUES_MAX].tolist()) if len(idx) > ARROWS_MAX else set(range(len(idx)))
    big = mag.max()
    unit = view.force_unit
    for k, i in enumerate(idx):
        length = 28 + 42 * (mag[k] / big)
        if values is None:
            d = np.array([F[i, 0], -F[i, 1]]) / mag[k]    # image y down
        else:                                          # along the view: a short arrow, pointing down
            fore = proj[k] / mag[k]
            d = np.array([F[i, 0], -F[i, 1]]) / proj[k] if fore > 1e-6 else np.array([0.0, 1.0])
            length *= max(fore, 1 / 3)
        gap = 2.3 * tri if rgb == REACTION else 0.0   # clear the support symbol
        pull = (P[i] + d * gap, P[i] + d * (gap + length), True)
        push = (P[i] - d * (length + gap), P[i] - d * gap, False)
        cands = [pull, push] if rgb != REACTION else [push, pull]
        placed = (np.array([a[0] for a in fr.arrows]), np.array([a[1] for a in fr.arrows])) if fr.arrows else None
        best = min(cands, key=lambda c: _crossings(c[0], c[1], segs, not c[2], rect)
                   + 0.5 * _crossings(c[0], c[1], placed, not c[2]))       # nor, less, on another arrow
        val = mag[k] / UNITS[unit]
        fr.arrows.append((best[0], best[1], rgb, f"{val:.3g} {unit}" if k in valued else "", best[2]))


def _velocity_arrows(fr, model, state, P, camera):
    v = state.v
    sp = np.hypot(v[:, 0], v[:, 1])
    # free bodies only: a joint of the structure that has a radius moves with the structure
    free = (model.radius > 0) & ~structural_mask(model)
    if not free.any():
        return
    vref = float(max(sp[free].max(), np.hypot(*model.v0[free].T).max()))
    moving = np.flatnonzero((sp > 0.02 * vref) & free)
    if not len(moving):
        return
    for i in moving:
        d = np.array([v[i, 0], -v[i, 1]]) / sp[i]
        r_px = model.radius[i] * camera.scale
        length = 12 + 48 * sp[i] / vref
        tail = P[i] + d * r_px
        fr.arrows.append((tail, tail + d * length, VELOCITY, f"{sp[i]:.2g} m/s", True))
