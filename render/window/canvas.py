"""The window's drawing path: the lecture frame's geometry as GGUI canvas primitives, and its text
as a layer that is rasterised only when it changes.

Measured under Xvfb + lavapipe at 1280×720 (README, "The window"): `canvas.set_image` of a full
frame costs 35–55 ms even from a ready RGBA8 array (a texture is made, filled and sampled every
frame), so nothing here uploads a picture per frame. Geometry (rods, halos, ghost, supports,
arrows, nodes, the colour bar) goes straight to `canvas.lines` / `triangles` / `circles` with
per-vertex colours. GGUI draws no text and `set_image` cannot blend over geometry, so the text
(labels, title, ticks, values, ids) is drawn by Pillow into an image and each of its non-white
pixels becomes a one-pixel disc (`canvas.circles`, exact colour, blended over white as Pillow drew
it); label boxes get white quads under their text, so a rod passes *under* its label as in the
lecture frames. The text layer is rebuilt only when its content changes, at most `TEXT_HZ` times a
second; between rebuilds its discs are drawn from the same vertex buffer without any rewrite.
"""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from render.frame import GHOST, NODE, UNITS, YIELD_HALO, colour_table
from render.overlay import arrowhead

TEXT_HZ = 10.0                     # text layer rebuilds per second, at most
BACKGROUND = (255, 255, 255)


def get_font(size):
    try:                           # the lecture frames' font, whatever render/overlay.py chose
        from render.overlay import font
        return font(size)
    except Exception:              # noqa: BLE001 - a font is a font
        return ImageFont.load_default(size=size)


def ggui_core(canvas):
    """GGUI's C++ canvas behind `canvas` (a `ti.ui.Canvas` of Taichi 1.7), or None (another object:
    a test's fake canvas). Taichi's own `canvas.lines` / `triangles` / `circles` copy the Taichi
    fields they are given into a NumPy vertex buffer with a kernel instantiated for each field
    (three or four kernels per primitive group, ≈ 20 ms each to build even from the warm kernel
    cache: 1.2 s of the window's first frame), then hand that array to this C++ canvas. `Prims`
    fills the same buffer with NumPy and hands it over itself: no kernel at all."""
    try:
        from taichi.ui.canvas import Canvas
        from taichi.ui.utils import get_field_info
    except ImportError:
        return None
    core = getattr(canvas, "canvas", None) if isinstance(canvas, Canvas) else None
    if core is None or not all(hasattr(core, k) for k in ("lines", "triangles", "circles")):
        return None
    return core, get_field_info


VBO = 12      # GGUI's vertex: position 3, normal 3, texture coordinates 2, RGBA 4 (float32)


class Prims:
    """Fixed-capacity vertex buffers per named primitive group; unused slots parked off-screen.
    Coordinates are canvas pixels (y down, origin top left of the window). Each group is GGUI's
    own vertex buffer layout (`VBO` float32 per vertex, what Taichi's canvas copies its fields
    into), given straight to GGUI's C++ canvas (`ggui_core`); on any other canvas object, through
    the public `lines` / `triangles` / `circles` calls with Taichi fields made from it."""

    def __init__(self, canvas, width, height):
        self.cv, self.W, self.H = canvas, float(width), float(height)
        self.core = ggui_core(canvas)
        self.pool = {}

    def _fields(self, key, n, radius=False):
        """The group `key` with room for n vertices: [capacity, vertex buffer, has radius,
        fallback fields (None until needed, or stale), vertices in use, digest of the upload]."""
        have = self.pool.get(key)
        if have is None or have[0] < n:
            cap = max(8, 1 << int(np.ceil(np.log2(max(n, 1)))))
            have = self.pool[key] = [cap, np.zeros((cap, VBO), np.float32), radius, None, -1]
        return have

    def _upload(self, f, pts, rgb, rad=None):
        # data that did not change since the last frame (supports, colour bar, a paused
        # structure) is not written again
        # a run blowing up between two checks can put points far off the canvas: clip them before
        # float32 (which would overflow to inf)
        pts = np.clip(np.asarray(pts, float), -1e30, 1e30).astype(np.float32)
        rgb32 = np.asarray(rgb, np.float32)
        digest = hash((pts.tobytes(), rgb32.tobytes(), pts.shape, rgb32.shape,
                       None if rad is None else np.asarray(rad, np.float32).tobytes()))
        if len(f) > 5 and f[5] == digest:
            f[4] = len(pts)
            return
        self._store(f, pts, rgb, rad)
        f[5:] = [digest]

    def _store(self, f, pts, rgb, rad=None):
        vbo = f[1]
        vbo[:] = 0.0
        vbo[:, 0:2] = -10.0                      # parked off-screen, black
        vbo[:, 11] = 1.0                         # opaque (GGUI's alpha for an RGB colour)
        n = len(pts)
        if n:
            vbo[:n, 0] = pts[:, 0] / self.W
            vbo[:n, 1] = 1.0 - pts[:, 1] / self.H
            vbo[:n, 8:11] = np.broadcast_to(np.asarray(rgb, np.float32) / 255.0, (n, 3))
            if rad is not None:
                vbo[:n, 3] = np.broadcast_to(np.asarray(rad, np.float32), (n,)) / self.H
        f[3] = None                              # the fallback's fields are stale
        f[4] = n

    def _fallback(self, f):
        """Taichi fields holding group f (for a canvas that is not GGUI's own)."""
        if f[3] is None:
            import taichi as ti
            cap, vbo = f[0], f[1]
            v, c = ti.Vector.field(2, ti.f32, cap), ti.Vector.field(3, ti.f32, cap)
            v.from_numpy(np.ascontiguousarray(vbo[:, 0:2]))
            c.from_numpy(np.ascontiguousarray(vbo[:, 8:11]))
            r = None
            if f[2]:
                r = ti.field(ti.f32, cap)
                r.from_numpy(np.ascontiguousarray(vbo[:, 3]))
            f[3] = (v, c, r)
        return f[3]

    def _draw(self, kind, f, width_px=None):
        if f is None or f[4] <= 0:
            return
        if self.core is not None:
            core, info = self.core
            vbo = info(f[1])
            if kind == "lines":
                core.lines(vbo, info(None), True, (0.5, 0.5, 0.5), width_px / self.H)
            elif kind == "triangles":
                core.triangles(vbo, info(None), True, (0.5, 0.5, 0.5))
            else:
                core.circles(vbo, True, True, (0.5, 0.5, 0.5), 1.0)
            return
        v, c, r = self._fallback(f)
        if kind == "lines":
            self.cv.lines(v, width=width_px / self.H, per_vertex_color=c)
        elif kind == "triangles":
            self.cv.triangles(v, per_vertex_color=c)
        else:
            self.cv.circles(v, radius=1.0, per_vertex_color=c, per_vertex_radius=r)

    def lines(self, key, p0, p1, rgb, width_px, upload=True):
        if not upload:
            f = self.pool.get(key)
        else:
            p0, p1 = np.asarray(p0, float).reshape(-1, 2), np.asarray(p1, float).reshape(-1, 2)
            if len(p0) == 0:
                return
            f = self._fields(key, 2 * len(p0))
            rgb = np.asarray(rgb, float)
            self._upload(f, np.stack([p0, p1], 1).reshape(-1, 2),
                         np.repeat(rgb, 2, axis=0) if rgb.ndim == 2 else rgb)
        self._draw("lines", f, width_px)

    def triangles(self, key, pts, rgb, upload=True):
        if not upload:
            f = self.pool.get(key)
        else:
            pts = np.asarray(pts, float).reshape(-1, 2)
            if len(pts) == 0:
                return
            f = self._fields(key, len(pts))
            self._upload(f, pts, rgb)
        self._draw("triangles", f)

    def circles(self, key, centres, r_px, rgb, upload=True):
        if not upload:
            f = self.pool.get(key)
        else:
            centres = np.asarray(centres, float).reshape(-1, 2)
            if len(centres) == 0:
                return
            f = self._fields(key, len(centres), radius=True)
            self._upload(f, centres, rgb, r_px)
        self._draw("circles", f)

    def hide(self, key):
        if key in self.pool:
            self.pool[key][4] = 0


def quads(p0, p1, half_width):
    """Two triangles per segment (arrow shafts, box fills): (6n, 2) points."""
    d = p1 - p0
    L = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    n = np.stack([-d[:, 1], d[:, 0]], 1) / L * half_width
    return np.stack([p0 + n, p0 - n, p1 + n, p1 + n, p0 - n, p1 - n], 1).reshape(-1, 2)


def boxes_to_triangles(boxes):
    """Axis-aligned boxes (n, 4: x0, y0, x1, y1) → (6n, 2) triangle points."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    a, c = b[:, [0, 1]], b[:, [2, 3]]
    ab, ca = np.stack([b[:, 2], b[:, 1]], 1), np.stack([b[:, 0], b[:, 3]], 1)
    return np.stack([a, ab, c, a, c, ca], 1).reshape(-1, 2)


class TextLayer:
    """Text items → Pillow → non-white pixels as one-pixel discs; label boxes as white quads."""

    def __init__(self, prims, width, height):
        self.p, self.W, self.H = prims, int(width), int(height)
        self.key = None
        self.built_at = -1e9
        self.pixels = 0

    def build(self, items, boxes):
        """items: (kind, xy, text, rgb, size, anchor) with kind 'text' | 'boxed'; boxes: extra white
        rectangles. Returns the label boxes (n, 4) actually drawn."""
        im = Image.new("RGB", (self.W, self.H), BACKGROUND)
        d = ImageDraw.Draw(im)
        drawn = list(boxes)
        for kind, xy, txt, rgb, size, anchor in items:
            f = get_font(size)
            l, t, r, b = d.textbbox((0, 0), txt, font=f)
            w, h = r - l, b - t
            x, y = xy
            if not (abs(x) < 1e6 and abs(y) < 1e6):   # off the canvas by far (a state running
                continue                                # away): nothing to draw, and Pillow overflows
            if anchor == "c":
                x, y = x - w / 2, y - h / 2
            elif anchor == "r":
                x, y = x - w, y - h / 2
            elif anchor == "l":
                y = y - h / 2
            if kind == "boxed":
                x0, y0 = x - 3, y - 3
                d.rounded_rectangle([x0, y0, x0 + w + 6, y0 + h + 6], radius=3, fill=BACKGROUND,
                                    outline=(120, 120, 120))
                drawn.append((x0 + 1, y0 + 1, x0 + w + 5, y0 + h + 5))
            d.text((x - l, y - t), txt, fill=tuple(rgb), font=f)
        a = np.asarray(im)
        ys, xs = np.nonzero(np.asarray(im.convert("L")) < 255)   # non-white (as fast as Pillow)
        self.pixels = len(xs)
        self.p.hide("text_box")
        self.p.hide("text_px")
        if drawn:
            self.p._upload(self.p._fields("text_box", 6 * len(drawn)), boxes_to_triangles(drawn), BACKGROUND)
        if len(xs):
            self.p._upload(self.p._fields("text_px", len(xs), radius=True), np.stack([xs + 0.5, ys + 0.5], 1),
                           a[ys, xs], 0.56)
        return np.asarray(drawn, float).reshape(-1, 4)

    def draw(self):
        """Draw the current layer (no upload); call after the geometry."""
        self.p.triangles("text_box", None, None, upload=False)
        self.p.circles("text_px", None, None, None, upload=False)


def colourbar_geometry(fmax, unit, W, H, size, marks=()):
    """The lecture colour bar (same place and ticks as render/overlay.py): gradient triangles,
    outline segments and tick texts; the yield forces within the scale (`marks`) as orange "Fy"
    marks at the bar's left."""
    ticks = [(frac, "0" if frac == 0 else f"{frac * fmax / UNITS[unit]:+.3g}") for frac in (-1, -0.5, 0, 0.5, 1)]
    widest = max(get_font(size).getlength(t) for _, t in ticks)
    x1 = min(W - 60, W - 10 - 6 - widest)          # the tick values end inside the canvas, left of the panel
    x0 = x1 - 20
    y0, y1 = int(H * 0.14), int(H * 0.80)
    k = 48
    cols = np.array(colour_table(k + 1), float)          # bottom = −fmax … top = +fmax
    ys = y1 - np.arange(k + 1) / k * (y1 - y0)
    pts, rgb = [], []
    for q in range(k):
        a, b = ys[q], ys[q + 1]
        pts += [(x0, a), (x1, a), (x1, b), (x0, a), (x1, b), (x0, b)]
        rgb += [cols[q], cols[q], cols[q + 1], cols[q], cols[q + 1], cols[q + 1]]
    seg0 = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    seg1 = [(x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    items = [("text", (x0 - 6, y0 - size * 1.1), f"N [{unit}]", (20, 20, 20), size, "l")]
    for frac, txt in ticks:
        y = y1 - (frac + 1) / 2 * (y1 - y0)
        seg0.append((x1, y))
        seg1.append((x1 + 4, y))
        items.append(("text", (x1 + 6, y), txt, (20, 20, 20), size, "l"))
    for m in marks:
        y = y1 - (m / fmax + 1) / 2 * (y1 - y0)
        items.append(("text", (x0 - 4 - 1.3 * size, y), "Fy", (230, 120, 0), size, "l"))
    return np.array(pts), np.array(rgb), np.array(seg0, float), np.array(seg1, float), items


def clip_outside_boxes(p0, p1, boxes):
    """Segments p0→p1 with the parts inside any box removed: (q0, q1, index of the source rod)."""
    if not len(boxes) or not len(p0):
        return p0, p1, np.arange(len(p0))
    d = p1 - p0
    with np.errstate(divide="ignore", invalid="ignore"):
        tx0 = (boxes[None, :, 0] - p0[:, None, 0]) / d[:, None, 0]
        tx1 = (boxes[None, :, 2] - p0[:, None, 0]) / d[:, None, 0]
        ty0 = (boxes[None, :, 1] - p0[:, None, 1]) / d[:, None, 1]
        ty1 = (boxes[None, :, 3] - p0[:, None, 1]) / d[:, None, 1]
    # a segment parallel to an axis: inside the slab for all t or for none
    inx = (p0[:, None, 0] > boxes[None, :, 0]) & (p0[:, None, 0] < boxes[None, :, 2])
    iny = (p0[:, None, 1] > boxes[None, :, 1]) & (p0[:, None, 1] < boxes[None, :, 3])
    zx, zy = (d[:, 0] == 0)[:, None], (d[:, 1] == 0)[:, None]
    lo = np.maximum(np.where(zx, np.where(inx, -np.inf, np.inf), np.minimum(tx0, tx1)),
                    np.where(zy, np.where(iny, -np.inf, np.inf), np.minimum(ty0, ty1)))
    hi = np.minimum(np.where(zx, np.where(inx, np.inf, -np.inf), np.maximum(tx0, tx1)),
                    np.where(zy, np.where(iny, np.inf, -np.inf), np.maximum(ty0, ty1)))
    lo, hi = np.clip(lo, 0, 1), np.clip(hi, 0, 1)
    hit = hi > lo
    if not hit.any():
        return p0, p1, np.arange(len(p0))
    q0, q1, src = [], [], []
    for r in range(len(p0)):
        cuts = sorted((lo[r, b], hi[r, b]) for b in np.flatnonzero(hit[r]))
        t = 0.0
        for a, b in cuts + [(1.0, 1.0)]:
            if a > t:
                q0.append(p0[r] + t * d[r])
                q1.append(p0[r] + a * d[r])
                src.append(r)
            t = max(t, b)
    return np.array(q0).reshape(-1, 2), np.array(q1).reshape(-1, 2), np.array(src, int)


def arrow_geometry(arrows, width):
    """Frame arrows (tail, head, rgb, text, at_head) → shaft segments, head triangles, colours."""
    p0, p1, cols, tri, tcol = [], [], [], [], []
    for tail, head, rgb, _txt, _at in arrows:
        h = arrowhead(tail, head, width)
        if h is None:
            continue
        u, base, corners = h
        p0.append(tail)
        p1.append(base + u * 1.0)
        cols.append(rgb)
        tri += list(corners)
        tcol += [rgb] * 3
    return (np.array(p0).reshape(-1, 2), np.array(p1).reshape(-1, 2), np.array(cols, float).reshape(-1, 3),
            np.array(tri).reshape(-1, 2), np.array(tcol, float).reshape(-1, 3))


def arrow_text_spot(tail, head, txt, size, at_head):
    """Where render/overlay.py puts an arrow's value: beyond the end away from the node."""
    f = get_font(size)
    l, t, r, b = f.getbbox(txt)
    u = (head - tail) / max(np.hypot(*(head - tail)), 1e-9)
    reach = 0.5 * abs(u[0]) * (r - l) + 0.5 * abs(u[1]) * (b - t) + 5
    return head + u * reach if at_head else tail - u * reach


def support_geometry(supports):
    """Frame supports → white fill triangles, outline segments, wheel centres/radii."""
    tri, s0, s1, wc, wr = [], [], [], [], []
    for pts, wheels in supports:
        pts = [np.asarray(p, float) for p in pts]
        tri += pts[:3]
        for a in range(len(pts)):
            s0.append(pts[a])
            s1.append(pts[(a + 1) % len(pts)])
        for c, r in wheels:
            wc.append(c)
            wr.append(r)
    return (np.array(tri).reshape(-1, 2), np.array(s0).reshape(-1, 2), np.array(s1).reshape(-1, 2),
            np.array(wc, float).reshape(-1, 2), np.array(wr, float))


__all__ = ["Prims", "TextLayer", "quads", "clip_outside_boxes", "colourbar_geometry", "arrow_geometry",
           "arrow_text_spot", "support_geometry", "GHOST", "NODE", "YIELD_HALO", "TEXT_HZ"]
