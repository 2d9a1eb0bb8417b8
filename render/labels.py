"""Label placement: text boxes that never overlap each other, an arrow, a node marker or a
support, in O(n log n) (the sort of the rod labels by importance; the rest is linear): a grid of 2-px
cells marks every placed box and obstacle; a candidate box is free when none of its cells is taken.

Order (most important first): arrow values, node ids, rod labels by priority (selected, yielded,
largest |N| — `frame._label_requests` sorts them). A label with no free spot is left out; the
frame then says how many rod labels it shows.
"""
from __future__ import annotations

import math

import numpy as np


ROD_SPOTS = (0.5, 0.36, 0.64, 0.25, 0.75)       # where along its rod a label may sit
ROD_SPOTS_3D = ROD_SPOTS + (0.43, 0.57, 0.3, 0.7, 0.18, 0.82)   # projected rods cross: more spots


class Grid:
    """Occupancy on a grid of small cells (2 px): a box is free when none of the cells it touches is
    taken. Conservative (a box is rounded out to whole cells), so free boxes never overlap."""

    def __init__(self, width, height, cell=2.0):
        self.cell = float(cell)
        self.m = np.zeros((int(height // cell) + 2, int(width // cell) + 2), bool)

    def _r(self, b):
        c, (ny, nx) = self.cell, self.m.shape
        x0, y0 = max(0, int(math.floor(b[0] / c))), max(0, int(math.floor(b[1] / c)))
        x1, y1 = min(nx, int(math.ceil(b[2] / c))), min(ny, int(math.ceil(b[3] / c)))
        return x0, y0, x1, y1

    def free(self, b):
        x0, y0, x1, y1 = self._r(b)
        return not self.m[y0:y1, x0:x1].any()

    def add(self, b):
        x0, y0, x1, y1 = self._r(b)
        self.m[y0:y1, x0:x1] = True

    def add_squares(self, centres, half):
        """Many squares of half-width `half` [px] at once (node markers of a dense frame)."""
        centres = np.asarray(centres, float).reshape(-1, 2)
        if not len(centres):
            return
        c = self.cell
        k = int(math.ceil(half / c))
        g = np.arange(-k, k + 1)
        oy, ox = [a.ravel() for a in np.meshgrid(g, g, indexing="ij")]
        cx = np.floor(centres[:, 0] / c).astype(np.int64)
        cy = np.floor(centres[:, 1] / c).astype(np.int64)
        x, y = (cx[:, None] + ox[None]).ravel(), (cy[:, None] + oy[None]).ravel()
        ny, nx = self.m.shape
        ok = (x >= 0) & (x < nx) & (y >= 0) & (y < ny)
        self.m[y[ok], x[ok]] = True

    def add_segment(self, p, q, half_width):
        """An arrow shaft: small squares along it."""
        L = float(math.hypot(q[0] - p[0], q[1] - p[1]))
        n = max(1, int(L // self.cell) + 1)
        pts = p[None] + (q - p)[None] * (np.arange(n + 1) / n)[:, None]
        self.add_squares(pts, half_width)


def inside(b, rect):
    return b[0] >= rect[0] and b[1] >= rect[1] and b[2] <= rect[2] and b[3] <= rect[3]


def place(fr, measure, text_px):
    """Positions for the frame's texts. measure(text, small) → (w, h) px. Fills fr.boxes with every
    placed box (x0, y0, x1, y1, kind) and fr.labels with the placed rod labels (centre, text).
    Returns (arrow label centres (None where dropped), node label centres, shown rod labels)."""
    W, H = fr.width, fr.height
    rect = fr.layout.drawing if fr.layout else (0, 0, W, H)
    g = Grid(W, H)
    pad = 3.0
    # obstacles: node markers, discs, supports, arrow shafts and heads
    if fr.nodes:
        r = max(r for _, r in fr.nodes)
        g.add_squares([c for c, _ in fr.nodes], r + 1)
    if fr.arrays is not None and len(fr.arrays["dots_c"]):
        g.add_squares(fr.arrays["dots_c"], float(np.max(fr.arrays["dots_r"])) + 1)
    for c, r, _ in fr.discs:
        g.add((c[0] - r, c[1] - r, c[0] + r, c[1] + r))
    for pts, wheels in fr.supports:
        P = np.asarray(pts, float)
        g.add((*P.min(axis=0), *P.max(axis=0)))
        for c, r in wheels:
            g.add((c[0] - r, c[1] - r, c[0] + r, c[1] + r))
    for tail, head, *_ in fr.arrows:
        g.add_segment(np.asarray(tail, float), np.asarray(head, float), 3.0)
    fr.boxes = []
    # arrow values: beyond the free end, else beside it
    arrow_spots = []
    for tail, head, rgb, txt, at_head in fr.arrows:
        if not txt:
            arrow_spots.append(None)
            continue
        w, h = measure(txt, True)
        u = (head - tail) / max(float(np.hypot(*(head - tail))), 1e-9)
        end, sgn = (head, 1.0) if at_head else (tail, -1.0)
        n = np.array([-u[1], u[0]])
        reach = 0.5 * abs(u[0]) * w + 0.5 * abs(u[1]) * h + 5
        L = float(np.hypot(*(head - tail)))
        cands = [end + sgn * u * reach]
        for along in (0.5 * w, 0.0, -0.5 * L, -0.5 * w, -L):
            for side in (0.5 * h + 6, -(0.5 * h + 6), 0.5 * h + 16, -(0.5 * h + 16)):
                cands.append(end + sgn * u * along + n * side)
        arrow_spots.append(_first_free(g, cands, w, h, pad * 0.3, rect, fr.boxes, "arrow"))
    # node ids: small, beside the marker, in the quadrant with room
    node_spots = []
    for c, txt, r, dirs in fr.node_labels:
        w, h = measure(txt, False)
        # the directions farthest (in angle) from the node's rods first, so the id sits in a gap
        D = [np.array(d) / np.hypot(*d) for d in ((-1, -1), (1, -1), (-1, 1), (1, 1), (0, -1), (-1, 0), (1, 0), (0, 1))]
        if len(dirs):
            R = np.asarray(dirs)
            D.sort(key=lambda u: float((R @ u).max()))
        cands = [c + u * min((r + 6 + 0.5 * (w if k == 0 else h)) / abs(u[k]) for k in (0, 1) if abs(u[k]) > 0.1)
                 for u in D]
        node_spots.append(_first_free(g, cands, w, h, 1.0, rect, fr.boxes, "node"))
    # rod labels, most important first, up to the density cap
    from .frame import max_labels
    cap = max_labels(fr.layout) if fr.layout else 10 ** 9
    shown = []
    spots = ROD_SPOTS_3D if getattr(fr, "depth_order", False) else ROD_SPOTS
    for p0, p1, txt, _ in fr.rod_labels:
        if len(shown) >= cap:
            break
        w, h = measure(txt, True)
        cands = [p0 + f * (p1 - p0) for f in spots]
        c = _first_free(g, cands, w + 6, h + 6, 0.0, rect, fr.boxes, "rod")
        if c is not None:
            shown.append((c, txt))
    fr.labels = shown
    return arrow_spots, node_spots, shown


def _first_free(g, cands, w, h, pad, rect, boxes, kind):
    for c in cands:
        b = (c[0] - w / 2 - pad, c[1] - h / 2 - pad, c[0] + w / 2 + pad, c[1] + h / 2 + pad)
        if inside(b, rect) and g.free(b):
            g.add(b)
            boxes.append(b + (kind,))
            return c
    return None
