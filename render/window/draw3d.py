"""The 3D window's geometry in a GGUI scene (a helper of render/window/app3d.py): rods as lines
coloured by axial force with the 2D colour scale (render/frame.py `force_colours`), halos for
yielding / buckled rods and the selection pushed slightly behind the rods (the depth test keeps
the rod over its halo), particles as spheres, supports as pin glyphs (a square pyramid under the
joint along its most nearly downward restrained axis, as in render/camera3d.py; two small
wheels where a component is free), loads (green) and reactions (purple) as arrows, the wall box.

Fixed-capacity Taichi fields per named group, drawn with `vertex_count` / `index_count`, so an
unchanged group is not uploaded again. The deprecated `ti.ui.Scene()` is used on purpose: in
Taichi 1.7.4 its vertex buffers are cached per field, while `window.get_scene()` builds a fresh
numpy buffer on every call."""
from __future__ import annotations

import numpy as np

from render.frame import BUCKLE_HALO, GHOST, NODE, YIELD_HALO, force_colours

LOAD = (0, 150, 0)
REACTION = (140, 60, 170)
HIGHLIGHT = (0, 190, 215)
ALARM = (225, 0, 225)
WALL = (150, 150, 150)
ROD_PX = 5.0          # rod line width [px]
HALO_PX = 8.0         # extra width of a halo


class Scene3D:
    def __init__(self, ti, scene):
        self.ti, self.scene = ti, scene
        self.pool = {}

    def _fields(self, key, n, radius=False):
        ti = self.ti
        have = self.pool.get(key)
        if have is None or have["cap"] < n:
            cap = max(8, 1 << int(np.ceil(np.log2(max(n, 1)))))
            have = self.pool[key] = {"cap": cap, "v": ti.Vector.field(3, ti.f32, cap),
                                     "c": ti.Vector.field(3, ti.f32, cap),
                                     "r": ti.field(ti.f32, cap) if radius else None, "digest": None, "n": 0}
        return have

    def _upload(self, f, pts, rgb, rad=None):
        pts = np.asarray(pts, np.float32).reshape(-1, 3)
        n = len(pts)
        rgb = np.broadcast_to(np.asarray(rgb, np.float32) / 255.0, (n, 3))
        digest = hash((pts.tobytes(), rgb.tobytes(), None if rad is None else np.asarray(rad, np.float32).tobytes()))
        f["n"] = n
        if f["digest"] == digest:
            return
        cap = f["cap"]
        v, c = np.zeros((cap, 3), np.float32), np.zeros((cap, 3), np.float32)
        v[:n], c[:n] = pts, rgb
        f["v"].from_numpy(v)
        f["c"].from_numpy(c)
        if rad is not None:
            r = np.zeros(cap, np.float32)
            r[:n] = np.broadcast_to(np.asarray(rad, np.float32), (n,))
            f["r"].from_numpy(r)
        f["digest"] = digest

    def lines(self, key, p0, p1, rgb, width_px):
        p0, p1 = np.asarray(p0, float).reshape(-1, 3), np.asarray(p1, float).reshape(-1, 3)
        if not len(p0):
            return
        f = self._fields(key, 2 * len(p0))
        rgb = np.asarray(rgb, float)
        self._upload(f, np.stack([p0, p1], 1), np.repeat(rgb, 2, axis=0) if rgb.ndim == 2 else rgb)
        self.scene.lines(f["v"], width=float(width_px), per_vertex_color=f["c"], vertex_count=f["n"])

    def spheres(self, key, centres, radius, rgb):
        centres = np.asarray(centres, float).reshape(-1, 3)
        if not len(centres):
            return
        f = self._fields(key, len(centres), radius=True)
        self._upload(f, centres, rgb, radius)
        self.scene.particles(f["v"], radius=1.0, per_vertex_color=f["c"], per_vertex_radius=f["r"],
                             index_count=f["n"])


def arrows(tails, heads, size):
    """Shaft and a four-line head per arrow: (p0, p1) segment arrays (3D)."""
    tails, heads = np.asarray(tails, float).reshape(-1, 3), np.asarray(heads, float).reshape(-1, 3)
    p0, p1 = [tails], [heads]
    for t, h in zip(tails, heads):
        d = h - t
        L = float(np.linalg.norm(d))
        if L < 1e-12:
            continue
        d /= L
        a = np.cross(d, [0.0, 0.0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(d, a)
        hl = min(size, 0.4 * L)
        for e in (a, -a, b, -b):
            p0.append(h[None])
            p1.append((h - hl * d + 0.45 * hl * e)[None])
    return np.concatenate(p0), np.concatenate(p1)


def pin_glyphs(x, support, size):
    """Pyramid edges under each supported joint, and wheel centres for rollers."""
    p0, p1, wheels = [], [], []
    for i in np.flatnonzero(support.any(axis=1)):
        sup = support[i]
        axis = 2 if sup[2] else (0 if sup[0] else 1)
        down = np.zeros(3)
        down[axis] = -1.0
        a, b = [np.eye(3)[k] for k in range(3) if k != axis]
        base = [x[i] + 1.6 * size * down + size * (p * a + q * b) for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        for k in range(4):
            p0 += [x[i], base[k]]
            p1 += [base[k], base[(k + 1) % 4]]
        if not sup.all():
            wheels += [x[i] + 1.9 * size * down + 0.55 * size * a, x[i] + 1.9 * size * down - 0.55 * size * a]
    return np.array(p0).reshape(-1, 3), np.array(p1).reshape(-1, 3), np.array(wheels).reshape(-1, 3)


def box_edges(box):
    c = np.array([[box[0 + 3 * i], box[1 + 3 * j], box[2 + 3 * k]] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    pairs = [(i, i ^ bit) for i in range(8) for bit in (1, 2, 4) if (i ^ bit) > i]
    return c[[p for p, _ in pairs]], c[[q for _, q in pairs]]


def draw_structure(d, model, xd, rod_force, fmax, cam, size, yielded=None, buckled=None, selection=None,
                   marked=(), reactions=None, loads=None, ghost=False, plastic=None):
    """Every group of one frame into Scene3D `d`. xd: drawn positions (N, 3); size: the
    structure's size [m] (glyphs and arrows scale with it); cam: the OrbitCamera (halos go a
    little behind the rods, away from the eye)."""
    _, _, back = cam.basis()
    behind = -0.004 * cam.distance * back
    n = model.rod_nodes
    p0, p1 = xd[n[:, 0]], xd[n[:, 1]]
    if ghost and model.n_rods:
        d.lines("ghost", model.x0[n[:, 0]] + 2 * behind, model.x0[n[:, 1]] + 2 * behind, GHOST, 2.0)
    if model.n_rods:
        if plastic is not None and yielded is not None:       # has yielded, not on the limit now: thin
            plastic = np.asarray(plastic, bool) & ~np.asarray(yielded, bool)
        for key, mask, rgb, extra in (("buckled", buckled, BUCKLE_HALO, HALO_PX), ("yielded", yielded, YIELD_HALO, HALO_PX),
                                      ("plastic", plastic, YIELD_HALO, HALO_PX / 2)):
            if mask is not None and np.any(mask):
                d.lines(key, p0[mask] + behind, p1[mask] + behind, rgb, ROD_PX + extra)
        marked = [r for r in marked if r < model.n_rods]
        if marked:
            d.lines("alarm", p0[marked] + behind, p1[marked] + behind, ALARM, ROD_PX + 14)
        if selection is not None and selection[0] == "rod" and selection[1] < model.n_rods:
            r = selection[1]
            d.lines("sel_rod", p0[[r]] + behind, p1[[r]] + behind, HIGHLIGHT, ROD_PX + 8)
        d.lines("rods", p0, p1, force_colours(rod_force, fmax), ROD_PX)
    r_node = 0.012 * size
    rad = np.where(model.radius > 0, model.radius, r_node)
    d.spheres("nodes", xd, rad, NODE)
    if selection is not None and selection[0] == "particle" and selection[1] < model.n_particles:
        i = selection[1]
        # a ring round the node: the larger sphere's centre goes far enough back that the node's
        # front stays in front of it
        d.spheres("sel_node", xd[[i]] - 1.8 * rad[i] * back, [1.7 * rad[i]], HIGHLIGHT)
    g0, g1, wheels = pin_glyphs(xd, model.support, 0.035 * size)
    if len(g0):
        d.lines("supports", g0, g1, NODE, 2.5)
    if len(wheels):
        d.spheres("wheels", wheels, 0.3 * 0.035 * size, NODE)
    L = 0.15 * size                       # the largest arrow
    for key, F, rgb in (("loads", loads, LOAD), ("reactions", reactions, REACTION)):
        if F is None:
            continue
        mag = np.linalg.norm(F, axis=1)
        k = np.flatnonzero(mag > 1e-9 * max(mag.max(initial=0), 1e-300))
        if not len(k):
            continue
        scale = L / mag[k].max()
        if key == "loads":                # a load pushes into its joint: the arrow ends there
            a0, a1 = arrows(xd[k] - scale * F[k], xd[k], 0.03 * size)
        else:                             # a reaction pushes into the support from beyond it
            a0, a1 = arrows(xd[k] - scale * F[k] - 0.06 * size * F[k] / mag[k, None], xd[k] - 0.06 * size * F[k] / mag[k, None], 0.03 * size)
        d.lines(key, a0, a1, rgb, 3.0)
    box = (model.walls or {}).get("box")
    if box is not None and len(box) == 6:
        b0, b1 = box_edges(box)
        d.lines("box", b0, b1, WALL, 1.5)
