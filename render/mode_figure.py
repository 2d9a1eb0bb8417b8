"""The structure check as a picture: one panel per mechanism, the structure in grey, the mode as
arrows at the joints that move and the displaced shape dashed (Pillow only, reads the model and
the check, writes nothing)."""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from .overlay import font   # DejaVu Sans, as in every other picture (Pillow's default set words without spaces)

INK = (40, 40, 40)
GREY = (150, 150, 150)
MODE = (214, 90, 20)
SUPPORT = (60, 110, 60)


def _arrow(d, a, b, rgb, w=3):
    d.line([tuple(a), tuple(b)], fill=rgb, width=w)
    v = b - a
    L = np.hypot(*v)
    if L < 1e-9:
        return
    u = v / L
    n = np.array([-u[1], u[0]])
    h = min(14.0, 0.45 * L)
    d.polygon([tuple(b), tuple(b - h * u + 0.5 * h * n), tuple(b - h * u - 0.5 * h * n)], fill=rgb)


def _dashed(d, a, b, rgb, w=2, dash=8):
    L = np.hypot(*(b - a))
    k = max(1, int(L // dash))
    for s in range(0, k, 2):
        p, q = a + (b - a) * s / k, a + (b - a) * min(s + 1, k) / k
        d.line([tuple(p), tuple(q)], fill=rgb, width=w)


def _support(d, p, sup, s):
    """A pin (both components) as a triangle, a roller as a triangle on a line (the free
    direction along the line)."""
    if sup.all():
        d.polygon([tuple(p), (p[0] - s, p[1] + 1.6 * s), (p[0] + s, p[1] + 1.6 * s)], outline=SUPPORT, width=2)
    elif sup[1]:        # y restrained: rolls along x
        d.polygon([tuple(p), (p[0] - s, p[1] + 1.4 * s), (p[0] + s, p[1] + 1.4 * s)], outline=SUPPORT, width=2)
        d.line([(p[0] - 1.4 * s, p[1] + 1.9 * s), (p[0] + 1.4 * s, p[1] + 1.9 * s)], fill=SUPPORT, width=2)
    elif sup[0]:        # x restrained: rolls along y
        d.polygon([tuple(p), (p[0] - 1.4 * s, p[1] - s), (p[0] - 1.4 * s, p[1] + s)], outline=SUPPORT, width=2)
        d.line([(p[0] - 1.9 * s, p[1] - 1.4 * s), (p[0] - 1.9 * s, p[1] + 1.4 * s)], fill=SUPPORT, width=2)


def panel_geometry(model, check, k, size, margins=(50, 70, 50, 50)):
    """Pixel positions of the structure (P) and of its shape displaced along mode k (Q), both
    (N, 2), and the joint indices. The largest mode arrow is 12% of the structure's size."""
    from engine.analysis.check import structure_joints
    joints = np.flatnonzero(structure_joints(model))
    x = model.x0[:, :2]
    xj = x[joints] if len(joints) else x
    span = float(np.ptp(xj, axis=0).max()) if len(xj) > 1 else 1.0
    span = span or 1.0
    shift = np.zeros_like(x)
    if k is not None:
        v = check.vectors[k][:, :2]
        shift = 0.12 * span * v / max(np.abs(v).max(), 1e-300)
    pts = np.vstack([xj, (x + shift)[joints]]) if len(joints) else x
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    lo, hi = lo - 0.05 * span, hi + 0.05 * span
    W, H = size
    left, top, right, bottom = margins
    s = min((W - left - right) / max(hi[0] - lo[0], 1e-12), (H - top - bottom) / max(hi[1] - lo[1], 1e-12))
    cx, cy = 0.5 * (lo + hi)
    def px(p):
        return np.stack([left + 0.5 * (W - left - right) + s * (p[:, 0] - cx),
                         top + 0.5 * (H - top - bottom) - s * (p[:, 1] - cy)], axis=1)
    return px(x), px(x + shift), joints


def draw_panel(model, check, k, size=(480, 400), labels=True):
    """The structure with mechanism k (or none: k = None) drawn on it."""
    W, H = size
    im = Image.new("RGB", size, (255, 255, 255))
    d = ImageDraw.Draw(im)
    P, Q, joints = panel_geometry(model, check, k, size)
    for a, b in model.rod_nodes:
        d.line([tuple(P[a]), tuple(P[b])], fill=GREY, width=3)
    if k is not None:
        moved = np.hypot(*(Q - P).T) > 1.0
        for a, b in model.rod_nodes:
            if moved[a] or moved[b]:          # the rods the mode moves, displaced, dashed
                _dashed(d, Q[a], Q[b], MODE)
    f = font(max(12, min(W, H) // 26))
    for i in joints:
        _support(d, P[i], model.support[i], 8)
        d.ellipse([P[i][0] - 4, P[i][1] - 4, P[i][0] + 4, P[i][1] + 4], fill=INK)
        if labels and len(joints) <= 40:
            v = Q[i] - P[i]
            if np.hypot(*v) > 2.0:        # a moving joint: the id on the side away from its arrow
                u = v / np.hypot(*v)
                n = np.array([u[1], -u[0]])
                n = n if n[0] >= 0 else -n        # to the right side (a support symbol sits left or below)
                c = P[i] + f.size * (n - u)       # behind the arrow, to one side
                d.text((c[0], c[1]), model.particle_ids[i], fill=INK, font=f, anchor="mm")
            else:
                d.text((P[i][0] + 6, P[i][1] - 18), model.particle_ids[i], fill=INK, font=f)
    if k is not None:
        for i in joints:
            if np.hypot(*(Q[i] - P[i])) > 2.0:
                _arrow(d, P[i], Q[i], MODE)
    title = check.mechanisms[k].description if k is not None else check.message
    kind = f"{check.mechanisms[k].kind} mechanism {k + 1} of {check.count}" if k is not None else ""
    d.text((10, 8), kind, fill=MODE, font=f)
    _wrapped(d, (10, 8 + f.size + 4), title, f, W - 20)
    return im


def _lines(d, text, f, width):
    words, line, out = text.split(), "", []
    for w in words:
        trial = (line + " " + w).strip()
        if d.textlength(trial, font=f) > width and line:
            out.append(line)
            line = w
        else:
            line = trial
    return out + [line] if line else out


def _wrapped(d, at, text, f, width):
    for n, line in enumerate(_lines(d, text, f, width)):
        d.text((at[0], at[1] + n * (f.size + 3)), line, fill=INK, font=f)


def mode_figure(model, check, path, per_row=3, panel=None):
    """Write a PNG: one panel per listed mechanism (the structure alone when it is stable) and the
    check's message underneath. Panels are wide for a wide structure. A 3D model is drawn through
    the default 3D camera (render/camera3d.py), its modes projected with it."""
    if getattr(model, "dim", 2) == 3:
        from dataclasses import replace
        from .camera3d import Camera3D, projected_model
        cam = Camera3D.for_model(model)
        check = replace(check, vectors=[cam.vectors(v) for v in check.vectors])
        model = projected_model(model, cam)
    if panel is None:
        ext = np.ptp(model.x0[:, :2], axis=0) if model.n_particles > 1 else np.ones(2)
        panel = (720, 380) if ext[0] > 2 * ext[1] else (480, 400)
    ks = list(range(len(check.mechanisms))) or [None]
    cols = min(per_row, len(ks))
    rows = (len(ks) + cols - 1) // cols
    f = font(15)
    counts = (f"structure check: j = {check.joints} joints, m = {check.rods} rods, r = {check.restraints} "
              f"restraints: {check.message}")
    width = cols * panel[0]
    n_lines = len(_lines(ImageDraw.Draw(Image.new("RGB", (1, 1))), counts, f, width - 20))
    foot = 16 + n_lines * (f.size + 3)          # room for every line of the message
    out = Image.new("RGB", (width, rows * panel[1] + foot), (255, 255, 255))
    for n, k in enumerate(ks):
        out.paste(draw_panel(model, check, k, panel), ((n % cols) * panel[0], (n // cols) * panel[1]))
    d = ImageDraw.Draw(out)
    _wrapped(d, (10, rows * panel[1] + 8), counts, f, out.size[0] - 20)
    from render.writer import save_png
    save_png(out, path)
    return out
