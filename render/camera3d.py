"""A 3D scene drawn through a camera: orthographic projection onto the view plane, then the 2D
frame pipeline (render/frame.py) on the projected structure, rods in depth order.

The camera looks at `target` (the structure's bounding-box centre) from the direction given by
`azimuth` (degrees from +x towards +y, about the vertical z axis) and `elevation` (degrees above
the x–y plane); `distance` [m] sets the zoom as a 30° lens would at that distance (None: fit the
frame); `orbit` turns the azimuth by that many degrees over an animation. The projection is
linear, so a magnified displacement projects to the magnified projected displacement and the 2D
drawing code (ghost, colours, halos, labels, arrows) works unchanged on the projected model.
Depth order: every frame the rods are sorted farthest first (mean depth of their drawn ends), so
nearer rods are drawn over farther ones, each with its halo just under it. Arrows show the true
force magnitudes; their lengths are foreshortened by the projection. Supports get a 3D pin glyph
(a square pyramid under the joint, drawn as its projected outline; wheels when free in some
direction). Software path only: no Vulkan, no display.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .frame import Camera, Layout, build_frame, fit_camera, legend_lines

TRIAD = (90, 90, 90)     # the x, y, z axis arrows in the drawing's corner
GLYPH = 0.7             # pin glyph and joint dots relative to the 2D support triangle and dots
FEET_ROOM = 60.0         # px under the supports (glyph and reaction), beyond the arrow room
NODE_IDS_MAX = 12        # auto node ids in 3D up to this many particles (2D: 40)
LENS_DEG = 30.0          # the field of view `distance` is measured with
DEFAULT = {"azimuth": 30.0, "elevation": 20.0, "distance": None, "orbit": 0.0}
ROD_FIELDS = ("rest_length", "EA", "yield_tension", "yield_compression", "damping", "rod_mass")


@dataclass
class Camera3D:
    azimuth: float = 30.0      # [deg]
    elevation: float = 20.0    # [deg]
    distance: float | None = None   # [m], None = fit
    orbit: float = 0.0         # [deg] turned over the animation
    target: tuple = (0.0, 0.0, 0.0)

    @classmethod
    def for_model(cls, model, spec=None):
        spec = {**DEFAULT, **(spec or {})}
        lo, hi = model.x0.min(axis=0), model.x0.max(axis=0)
        return cls(float(spec["azimuth"]), float(spec["elevation"]), spec["distance"],
                   float(spec["orbit"]), tuple((lo + hi) / 2))

    def basis(self, frac=0.0):
        """(right, up, back) unit vectors for the view at fraction `frac` of the orbit; `back`
        points from the target towards the eye."""
        az = math.radians(self.azimuth + self.orbit * frac)
        el = math.radians(self.elevation)
        back = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        right = np.array([-math.sin(az), math.cos(az), 0.0])
        return right, np.cross(back, right), back

    def project(self, X, frac=0.0):
        """(…, 2) view-plane coordinates [m] of points X (…, 3), target at the origin."""
        r, u, _ = self.basis(frac)
        rel = np.asarray(X, float) - np.asarray(self.target)
        return np.stack([rel @ r, rel @ u], axis=-1)

    def vectors(self, V, frac=0.0):
        """(…, 2) projections of free vectors V (…, 3) (forces, velocities)."""
        r, u, _ = self.basis(frac)
        V = np.asarray(V, float)
        return np.stack([V @ r, V @ u], axis=-1)

    def depth(self, X, frac=0.0):
        """Distance behind the target plane along the view [m] (larger = farther from the eye)."""
        _, _, b = self.basis(frac)
        return -((np.asarray(X, float) - np.asarray(self.target)) @ b)

    def words(self, frac=0.0):
        return f"view from azimuth {(self.azimuth + self.orbit * frac) % 360:.0f}°, elevation {self.elevation:.0f}°"


def projected_model(model, cam, frac=0.0, order=None):
    """The 2D model drawn for a 3D one: positions, loads and velocities projected, supports
    marked on both screen components of any restrained joint, rods in `order` (depth order)."""
    order = np.arange(model.n_rods) if order is None else np.asarray(order)
    kw = {k: getattr(model, k)[order] for k in ROD_FIELDS}
    euler = None if model.euler_load is None else model.euler_load[order]
    sup = model.support.any(axis=1)
    return model.with_changes(
        dim=2, x0=cam.project(model.x0, frac), v0=cam.vectors(model.v0, frac),
        support=np.stack([sup, sup], axis=1), rod_nodes=model.rod_nodes[order],
        rod_ids=[model.rod_ids[k] for k in order], euler_load=euler,
        load_force=cam.vectors(model.load_force, frac).reshape(-1, 2),
        move_force=cam.vectors(model.move_force, frac).reshape(-1, 2),
        gravity=cam.vectors(model.gravity, frac), walls=None, **kw)


def fit(model, view, cam, drawn=(), arrows=True):
    """The 2D pixel camera for the whole animation: every drawn configuration (3D arrays) fits,
    at every angle of the orbit (25 views along it); with a distance, the zoom of a 30° lens
    there, centred on the target."""
    layout = Layout.of(view.width, view.height, colourbar=model.n_rods > 0,
                       legend_lines=legend_lines(view.width, view.height))
    pts = [model.x0] + [np.asarray(d).reshape(-1, 3) for d in drawn] + _box_corners(model)
    pm = projected_model(model, cam)
    if cam.distance is not None:
        x0, y0, x1, y1 = layout.drawing
        half = cam.distance * math.tan(math.radians(LENS_DEG / 2))
        s = (y1 - y0) / (2 * half)
        return Camera(s, (x0 + x1) / 2, (y0 + y1) / 2, view.width, view.height)
    fracs = np.linspace(0.0, 1.0, 25) if cam.orbit else [0.0]
    flat = [cam.project(p, f) for f in fracs for p in pts]
    first = fit_camera(pm, view, flat, layout=layout, arrows=arrows)
    if not (arrows and model.support.any()):
        return first
    # room under the supports for their glyph and a reaction pushing up into it (60 px beyond
    # the arrow room fit_camera keeps on every side)
    sup = model.support.any(axis=1)
    feet = [cam.project(model.x0[sup], f) - np.array([0.0, FEET_ROOM / first.scale]) for f in fracs]
    return fit_camera(pm, view, flat + feet, layout=layout, arrows=arrows)


def _box_corners(model):
    b = (model.walls or {}).get("box")
    if not b:
        return []
    return [np.array([[b[0 + 3 * i], b[1 + 3 * j], b[2 + 3 * k]] for i in (0, 1) for j in (0, 1)
                      for k in (0, 1)], float)]


def build_frame3d(model, state, derived, view, camera, cam, fmax, t, frac=0.0, **kw):
    """The Frame of a 3D model's state, seen through `cam` (at fraction `frac` of its orbit) and
    mapped to pixels by `camera`; the keywords as render.frame.build_frame."""
    from engine.model.model import State, row_norm
    from .frame import drawn_positions
    xd = drawn_positions(model, state.x, view.scale)
    if model.n_rods:
        z = cam.depth(xd, frac)
        order = np.argsort(-(z[model.rod_nodes[:, 0]] + z[model.rod_nodes[:, 1]]), kind="stable")
    else:
        order = np.arange(0)
    pm = projected_model(model, cam, frac, order)
    st2 = State(cam.project(state.x, frac), cam.vectors(state.v, frac), state.eps_p[order], state.t)
    R3 = np.where(model.support, np.asarray(derived["reaction"], float), 0.0)
    d2 = {**derived, "rod_force": np.asarray(derived["rod_force"])[order], "reaction": cam.vectors(R3, frac)}
    Fext = model.external_force(t, with_gravity=False)
    if model.n_moving:
        Fext = Fext - model.moving_force(t)
    norms = {"loads": row_norm(Fext), "reactions": row_norm(R3),
             "moving": row_norm(model.move_force) if model.n_moving else np.zeros(0)}
    for key in ("yielded", "buckled"):
        if kw.get(key) is not None:
            kw[key] = np.asarray(kw[key])[order]
    v2 = _view2(view, order, model.n_particles)
    fr = build_frame(pm, st2, d2, v2, camera, fmax, t, norms=norms, **kw)
    fr.depth_order = True
    fr.nodes = [(c, GLYPH * r) for c, r in fr.nodes]     # a projection crowds its joints
    P = camera.px(cam.project(xd, frac))
    tri = _support_size(fr, pm, P)
    held = np.flatnonzero(model.support.any(axis=1))
    fr.supports = [_pin_glyph(model, cam, camera, frac, xd[i], model.support[i], tri) for i in held]
    # a support's glyph in the depth order too: after the rods farther than its joint, before
    # the nearer ones (drawn last, a far support's white glyph covered the rods in front of it)
    if model.n_rods:
        zr = 0.5 * (z[model.rod_nodes[order, 0]] + z[model.rod_nodes[order, 1]])     # descending
        fr.support_slots = [int(np.searchsorted(-zr, -cam.depth(xd[i], frac), side="right")) for i in held]
    fr.walls += _box_edges(model, cam, camera, frac)
    x0, y0, x1, y1 = fr.layout.drawing
    for p0, p1, name in axis_triad(cam, frac, (x0 + 34, y1 - 34), length=0.9 * fr.layout.text_px + 14):
        fr.arrows.append((p0, p1, TRIAD, name, True))
    fr.legend = "; ".join([cam.words(frac)] + ([fr.legend] if fr.legend else []))
    return fr


def _view2(view, order, n_particles):
    """The view with selected rods renumbered into depth order, no velocity arrows, node ids
    (when auto) only up to NODE_IDS_MAX joints."""
    from dataclasses import replace
    inv = np.empty(len(order), int)
    inv[order] = np.arange(len(order))
    sel = tuple(int(inv[k]) for k in view.selected_rods if 0 <= k < len(order))
    ids = view.node_ids
    if ids is None and n_particles > NODE_IDS_MAX:     # a projection crowds its joints: ids only
        ids = False                                     # on small structures (or --node-ids on)
    return replace(view, selected_rods=sel, velocities=False, node_ids=ids)


def _support_size(fr, pm, P):
    """The support glyph size [px], as build_frame's (from the median rod length on screen)."""
    W, H = fr.width, fr.height
    rod_px = max(2, int(round(min(W, H) / 110)))
    tri = max(9.0, rod_px * 3.5)
    if pm.n_rods:
        med = float(np.median(np.hypot(*(P[pm.rod_nodes[:, 1]] - P[pm.rod_nodes[:, 0]]).T)))
        tri = float(np.clip(0.4 * med, 2.0, tri))
    return GLYPH * tri


def _pin_glyph(model, cam, camera, frac, x, sup, tri):
    """A square pyramid, apex at the joint, base below it (along the restrained axis pointing
    most nearly down, −z if z is restrained), as its projected outline (convex hull); two wheels
    under the base when some component is free (a roller)."""
    axis = 2 if sup[2] else (0 if sup[0] else 1)
    s = tri / max(camera.scale, 1e-300)           # world size of one glyph unit [m]
    down = np.zeros(3)
    down[axis] = -1.0
    a, b = [k for k in range(3) if k != axis]
    ea, eb = np.eye(3)[a], np.eye(3)[b]
    base = [x + 1.6 * s * down + s * (p * ea + q * eb) for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    pts = camera.px(cam.project(np.array([x] + base), frac))
    hull = _hull(pts)
    wheels = []
    if not sup.all():
        c = camera.px(cam.project(np.array([x + (1.6 + 0.3) * s * down + 0.55 * s * ea,
                                            x + (1.6 + 0.3) * s * down - 0.55 * s * ea]), frac))
        wheels = [(c[0], tri * 0.28), (c[1], tri * 0.28)]
    return [tuple(p) for p in hull], wheels


def _hull(pts):
    """Convex hull of a few 2D points (monotone chain), counter-clockwise."""
    P = sorted(set(map(tuple, np.round(np.asarray(pts, float), 6))))
    if len(P) < 3:
        return [np.array(p) for p in P]
    cross = lambda o, a, b: (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    lower, upper = [], []
    for p in P:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(P):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return [np.array(p) for p in lower[:-1] + upper[:-1]]


def _box_edges(model, cam, camera, frac):
    """The 12 edges of a 3D wall box, projected."""
    corners = _box_corners(model)
    if not corners:
        return []
    C = camera.px(cam.project(corners[0], frac))
    edges = []
    for i in range(8):
        for bit in (1, 2, 4):
            j = i ^ bit
            if j > i:
                edges.append((C[i], C[j]))
    return edges


def axis_triad(cam, frac, corner, length=28.0):
    """Three short lines from `corner` [px] along the projected x, y, z axes: [(p0, p1, letter)]."""
    out = []
    for k, name in enumerate("xyz"):
        v = cam.vectors(np.eye(3)[k], frac)
        out.append((np.asarray(corner, float), np.asarray(corner, float) + length * np.array([v[0], -v[1]]), name))
    return out


