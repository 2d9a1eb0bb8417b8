"""Label placement: text boxes that never overlap each other, an arrow, a node marker or a
support, in O(n log n): a uniform grid of cells (about one text height wide) holds every placed
box and obstacle; a candidate box is tested only against what lies in the cells it covers.

Order (most important first): arrow values, node ids, rod labels by priority (selected, yielded,
largest |N| — `frame._label_requests` sorts them). A label with no free spot is left out; the
frame then says how many rod labels it shows.
"""
from __future__ import annotations

import math

import numpy as np


class Grid:
    def __init__(self, width, height, cell):
        self.cell = float(cell)
        self.nx, self.ny = int(width // cell) + 1, int(height // cell) + 1
        self.cells = {}
        self.boxes = []

    def _keys(self, b):
        c = self.cell
        for gx in range(max(0, int(b[0] // c)), min(self.nx, int(b[2] // c) + 1)):
            for gy in range(max(0, int(b[1] // c)), min(self.ny, int(b[3] // c) + 1)):
                yield gx, gy

    def free(self, b):
        for k in self._keys(b):
            for j in self.cells.get(k, ()):
                o = self.boxes[j]
                if b[0] < o[2] and o[0] < b[2] and b[1] < o[3] and o[1] < b[3]:
                    return False
        return True

    def add(self, b):
        j = len(self.boxes)
        self.boxes.append(tuple(b))
        for k in self._keys(b):
            self.cells.setdefault(k, []).append(j)

    def add_segment(self, p, q, half_width):
        """An arrow shaft: small boxes along it."""
        L = float(math.hypot(q[0] - p[0], q[1] - p[1]))
        n = max(1, int(L // self.cell) + 1)
        for k in range(n + 1):
            c = p + (q - p) * (k / n)
            self.add((c[0] - half_width, c[1] - half_width, c[0] + half_width, c[1] + half_width))


def inside(b, rect):
    return b[0] >= rect[0] and b[1] >= rect[1] and b[2] <= rect[2] and b[3] <= rect[3]


def place(fr, measure, text_px):
    """Positions for the frame's texts. measure(text, small) → (w, h) px. Fills fr.boxes with every
    placed box (x0, y0, x1, y1, kind) and fr.labels with the placed rod labels (centre, text).
    Returns (arrow label centres (None where dropped), node label centres, shown rod labels)."""
    W, H = fr.width, fr.height
    rect = fr.layout.drawing if fr.layout else (0, 0, W, H)
    g = Grid(W, H, max(8, text_px))
    pad = 3.0
    # obstacles: node markers, discs, supports, arrow shafts and heads
    for c, r in fr.nodes:
        g.add((c[0] - r - 1, c[1] - r - 1, c[0] + r + 1, c[1] + r + 1))
    for c, r, _ in fr.discs:
        if r < 40:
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
        w, h = measure(txt, True)
        u = (head - tail) / max(float(np.hypot(*(head - tail))), 1e-9)
        end, sgn = (head, 1.0) if at_head else (tail, -1.0)
        n = np.array([-u[1], u[0]])
        reach = 0.5 * abs(u[0]) * w + 0.5 * abs(u[1]) * h + 5
        cands = [end + sgn * u * reach, end - sgn * u * (0.5 * np.hypot(*(head - tail))) + n * (0.5 * h + 6),
                 end - sgn * u * (0.5 * np.hypot(*(head - tail))) - n * (0.5 * h + 6),
                 end + n * (0.5 * h + 6) + sgn * u * 0.5 * w, end - n * (0.5 * h + 6) + sgn * u * 0.5 * w]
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
        cands = [c + u * min((r + 3 + 0.5 * (w if k == 0 else h)) / abs(u[k]) for k in (0, 1) if abs(u[k]) > 0.1)
                 for u in D]
        node_spots.append(_first_free(g, cands, w, h, 1.0, rect, fr.boxes, "node"))
    # rod labels, most important first, up to the density cap
    from .frame import max_labels
    cap = max_labels(fr.layout) if fr.layout else 10 ** 9
    shown = []
    for p0, p1, txt, _ in fr.rod_labels:
        if len(shown) >= cap:
            break
        w, h = measure(txt, True)
        cands = [p0 + f * (p1 - p0) for f in (0.5, 0.36, 0.64, 0.25, 0.75)]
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


def boxes_overlap(boxes):
    """Pairs of intersecting boxes (for tests): sweep over x, O(n log n + pairs)."""
    order = sorted(range(len(boxes)), key=lambda k: boxes[k][0])
    active, bad = [], []
    for k in order:
        b = boxes[k]
        active = [j for j in active if boxes[j][2] > b[0]]
        for j in active:
            o = boxes[j]
            if b[1] < o[3] and o[1] < b[3]:
                bad.append((j, k))
        active.append(k)
    return bad
