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

    def free_segment(self, p, q):
        """Whether no cell along the segment p–q is taken (a leader line's path)."""
        c, (ny, nx) = self.cell, self.m.shape
        px, py, qx, qy = float(p[0]), float(p[1]), float(q[0]), float(q[1])
        n = max(1, int(math.hypot(qx - px, qy - py) // c) + 1)
        m = self.m
        for k in range(n + 1):
            t = k / n
            x = min(max(int((px + t * (qx - px)) / c), 0), nx - 1)
            y = min(max(int((py + t * (qy - py)) / c), 0), ny - 1)
            if m[y, x]:
                return False
        return True

    def add_segment(self, p, q, half_width):
        """An arrow shaft: small squares along it."""
        L = float(math.hypot(q[0] - p[0], q[1] - p[1]))
        n = max(1, int(L // self.cell) + 1)
        pts = p[None] + (q - p)[None] * (np.arange(n + 1) / n)[:, None]
        self.add_squares(pts, half_width)


def inside(b, rect):
    return b[0] >= rect[0] and b[1] >= rect[1] and b[2] <= rect[2] and b[3] <= rect[3]


def place(fr, measure, text_px):
    """Positions for the frame's texts. measure(text, kind) → (w, h) px, kind True (an arrow's
    value), False (a node id) or "rod" (a rod label, in the rod-label size). Fills fr.boxes with every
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
    for pts, half in getattr(fr, "keep_clear", ()):       # e.g. a moment pair's arcs (beams_draw)
        g.add_squares(pts, half)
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
        across = 0.5 * (abs(n[0]) * w + abs(n[1]) * h)       # the box's half extent across the arrow
        for along in (0.5 * w, 0.0, -0.5 * L, -0.5 * w, -L):
            for side in (across + 6, -(across + 6), across + 16, -(across + 16)):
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
    # rod labels, most important first, up to the density cap: on the rod, else beside it (either
    # side, just clear of the line), else a little farther with a leader line to the rod
    from .frame import label_all, max_labels
    cap = max_labels(fr.layout, fr.n_rods) if fr.layout else 10 ** 9
    leaders = label_all(fr.layout, fr.n_rods) if fr.layout else True      # off the rod: only to label all
    shown = []
    fr.leaders = []
    spots = ROD_SPOTS_3D if getattr(fr, "depth_order", False) else ROD_SPOTS
    for p0, p1, txt, _ in fr.rod_labels:
        if len(shown) >= cap:
            break
        w, h = measure(txt, "rod")
        c, foot = _rod_spot(g, p0, p1, w + 6, h + 6, spots, rect, fr.boxes, leaders)
        if c is not None:
            shown.append((c, txt))
            if foot is not None:
                fr.leaders.append((_box_edge(c, foot, w + 6, h + 6), foot))
                g.add_segment(np.asarray(fr.leaders[-1][0], float), np.asarray(foot, float), 1.0)
    fr.labels = shown
    return arrow_spots, node_spots, shown


def _rod_spot(g, p0, p1, w, h, spots, rect, boxes, leaders=True):
    """(centre, leader foot or None) of the first free spot for a w × h label of the rod p0–p1:
    on the rod; beside it, either side, just clear of the line; then k = 1 … LEADER_STEPS label
    heights farther, across the rod or straight up / down, on a leader line that crosses nothing."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    c = _first_free(g, [p0 + f * (p1 - p0) for f in spots], w, h, 0.0, rect, boxes, "rod")
    if c is not None or not leaders:
        return c, None
    d = p1 - p0
    L = float(np.hypot(*d))
    if L < 1e-9:
        return None, None
    n = np.array([-d[1], d[0]]) / L
    across = 0.5 * (abs(n[0]) * w + abs(n[1]) * h) + 2.0      # the box's half extent across the rod
    up = np.array([0.0, -1.0])
    vert = 0.5 * h + 2.0
    for k in range(LEADER_STEPS + 1):
        step = k * (0.9 * h + 4)
        ways = ((n, across), (-n, across)) if not k else ((n, across), (-n, across), (up, vert), (-up, vert))
        for f in (spots if not k else spots[:3]):
            foot = p0 + f * d
            for u, clear in ways:
                c = foot + u * (clear + step)
                b = (c[0] - w / 2, c[1] - h / 2, c[0] + w / 2, c[1] + h / 2)
                if not (inside(b, rect) and g.free(b)):
                    continue
                if k and not _leader_free(g, c, foot, w, h):
                    continue
                g.add(b)
                boxes.append(b + ("rod",))
                return c, (foot if k else None)
    return None, None


LEADER_STEPS = 6        # a rod label may sit up to this many label heights off its rod, on a leader


def _leader_free(g, c, foot, w, h):
    """The leader from the box at c to its rod point crosses no placed text, marker or arrow
    (its last 4 px, at the rod, may touch the rod's own node markers)."""
    a = _box_edge(c, foot, w, h)
    d = np.asarray(foot, float) - a
    L = float(np.hypot(*d))
    if L <= 4.0:
        return True
    return g.free_segment(a, a + d * (1 - 4.0 / L))


def _box_edge(c, foot, w, h):
    """Where the segment from a box's centre c towards foot leaves the w × h box."""
    d = np.asarray(foot, float) - np.asarray(c, float)
    t = min(0.5 * w / abs(d[0]) if abs(d[0]) > 1e-9 else np.inf, 0.5 * h / abs(d[1]) if abs(d[1]) > 1e-9 else np.inf, 1.0)
    return np.asarray(c, float) + t * d


def _first_free(g, cands, w, h, pad, rect, boxes, kind):
    for c in cands:
        b = (c[0] - w / 2 - pad, c[1] - h / 2 - pad, c[0] + w / 2 + pad, c[1] + h / 2 + pad)
        if inside(b, rect) and g.free(b):
            g.add(b)
            boxes.append(b + (kind,))
            return c
    return None
