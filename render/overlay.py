"""Text and annotations over a rendered frame (any backend): rod labels in the chosen unit,
load and reaction arrows with values, node ids, colour bar, title, time and legend, each in its
reserved region of the frame's `Layout`. The font is DejaVu Sans from matplotlib's data folder
(it has Δ, ε, ×, ≤ …), the same in frames, figures and the window; labels are placed by
`render.labels.place` (no overlaps, O(n log n))."""
import os
from functools import lru_cache

import numpy as np
from PIL import ImageDraw, ImageFont

from .frame import UNITS, YIELD_HALO, Layout, colour_table, legend_lines, rod_label_px
from .labels import place


def font_path(bold=False):
    """DejaVu Sans, bundled with matplotlib (a main dependency for exactly this)."""
    import importlib.util
    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    spec = importlib.util.find_spec("matplotlib")    # found without importing it (0.6 s)
    if spec is None or not spec.origin:
        raise RuntimeError("matplotlib is missing: it ships the DejaVu Sans font the pictures use "
                           "(pip install matplotlib)")
    return os.path.join(os.path.dirname(spec.origin), "mpl-data", "fonts", "ttf", name)


@lru_cache(maxsize=32)
def font(size, bold=False):
    return ImageFont.truetype(font_path(bold), int(size))


def draw_overlay(im, fr):
    d = ImageDraw.Draw(im)
    W, H = im.size
    lay = fr.layout or Layout.of(W, H, colourbar=fr.colourbar is not None, legend_lines=legend_lines(W, H))
    fr.layout = lay
    s = lay.text_px
    small, big = font(s), font(int(s * 1.35))
    for tail, head, rgb, txt, at_head in fr.arrows:
        _arrow(d, tail, head, rgb, width=max(2, s // 5))
    tiny_px = max(9, int(s * 0.9))
    rod_px = rod_label_px(s, fr.n_rods)

    def measure(txt, kind):
        if kind == "rod":
            return _measure(txt, rod_px, False)
        return _measure(txt, s if kind else tiny_px, not kind)

    arrow_spots, node_spots, shown = place(fr, measure, s)
    for a, b in getattr(fr, "leaders", ()):
        d.line([tuple(a), tuple(b)], fill=(120, 120, 120), width=1)
    for (tail, head, rgb, txt, _), c in zip(fr.arrows, arrow_spots):
        if c is not None:
            _paste(im, c, _sprite(txt, s, False, tuple(rgb), False))
    for (_, txt, _, _), c in zip(fr.node_labels, node_spots):
        if c is not None:
            _paste(im, c, _sprite(txt, tiny_px, True, (60, 60, 60), False))
    for c, txt in shown:
        _paste(im, c, _sprite(txt, rod_px, False, (10, 10, 10), True))
    x0, y0, x1, y1 = lay.title
    if fr.title:
        tw = d.textlength(fr.title, font=big)
        d.text(((W - tw) / 2, y0 + (y1 - y0 - big.size) / 2), fr.title, fill=(20, 20, 20), font=big)
    if fr.subtitle:
        d.text((s * 0.6, y0 + (y1 - y0 - small.size) / 2), fr.subtitle, fill=(60, 60, 60), font=small)
    legend = fr.legend
    if fr.rod_labels and len(shown) < fr.n_rods:
        note = f"labels on {len(shown)} of {fr.n_rods} rods (largest |N|, yielded first)"
        nf = font(max(9, s - 2))
        tw = d.textlength(fr.title, font=big) if fr.title else 0
        if d.textlength(note, font=nf) < (W - tw) / 2 - s:     # the right of the title band
            d.text((W - d.textlength(note, font=nf) - s * 0.6, y0 + (y1 - y0 - nf.size) / 2), note,
                   fill=(60, 60, 60), font=nf)
        else:
            legend = f"{note}; {legend}" if legend else note
    if legend:
        _legend(d, legend, lay, font(max(9, s - 2)))
    if fr.colourbar and lay.colourbar:
        bar, pos = colourbar_image(fr.colourbar[0], fr.colourbar[1], lay.colourbar, s,
                                    tuple(fr.colourbar[2]) if len(fr.colourbar) > 2 else ())
        im.paste(bar, pos, bar)
    return im


@lru_cache(maxsize=8192)
def _measure(txt, size, bold):
    b = font(size, bold).getbbox(txt)
    return (b[2] - b[0], b[3] - b[1])


@lru_cache(maxsize=8192)
def _sprite(txt, size, bold, rgb, boxed):
    """A text (boxed: on a white rounded box) drawn once into a small RGBA image and pasted
    wherever it is placed: labels repeat from frame to frame, and a paste is ~20× cheaper than
    drawing TrueType text."""
    from PIL import Image
    f = font(size, bold)
    b = f.getbbox(txt)
    w, h = b[2] - b[0], b[3] - b[1]
    m = 3 if boxed else 0
    im = Image.new("RGBA", (w + 2 * m, h + 2 * m), (255, 255, 255, 0))
    d = ImageDraw.Draw(im)
    if boxed:
        d.rounded_rectangle([0, 0, w + 2 * m - 1, h + 2 * m - 1], radius=3, fill=(255, 255, 255, 255),
                            outline=(120, 120, 120, 255))
    d.text((m - b[0], m - b[1]), txt, fill=rgb + (255,), font=f)
    return im


def _paste(im, c, sprite):
    w, h = sprite.size
    im.paste(sprite, (int(round(c[0] - w / 2)), int(round(c[1] - h / 2))), sprite)


def _legend(d, text, lay, f):
    """Word-wrapped into the legend band; what does not fit is cut with an ellipsis."""
    x0, y0, x1, y1 = lay.legend
    if y1 - y0 < f.size:
        return
    width = x1 - x0 - 1.2 * lay.text_px
    lines, cur = [], ""
    for word in text.split(" "):
        t = f"{cur} {word}".strip()
        if d.textlength(t, font=f) <= width or not cur:
            cur = t
        else:
            lines.append(cur)
            cur = word
    lines.append(cur)
    fit = max(1, int((y1 - y0) // (f.size * 1.3)))
    if len(lines) > fit:
        lines = lines[:fit]
        lines[-1] = lines[-1][: max(0, len(lines[-1]) - 2)] + " …"
    for k, line in enumerate(lines):
        d.text((x0 + 0.6 * lay.text_px, y0 + 0.15 * lay.text_px + k * f.size * 1.3), line,
               fill=(60, 60, 60), font=f)


def arrowhead(tail, head, width):
    """An arrow's head [px], the one rule of the pictures and the window: (the unit direction u,
    the head's base point, its triangle (3, 2)), or None for an arrow of no length. The head is
    12 + width long (at most half the arrow), 0.9 of that wide."""
    v = head - tail
    L = float(np.hypot(*v))
    if L <= 0:
        return None
    u = v / L
    n = np.array([-u[1], u[0]])
    hl = min(12 + width, 0.5 * L)
    base = head - u * hl
    return u, base, np.array([head, base + n * hl * 0.45, base - n * hl * 0.45])


def _arrow(d, tail, head, rgb, width):
    d.line([tuple(tail), tuple(head)], fill=rgb, width=width)
    h = arrowhead(tail, head, width)
    if h is not None:
        d.polygon([tuple(p) for p in h[2]], fill=rgb)


@lru_cache(maxsize=16)
def colourbar_image(fmax, unit, rect, s, marks=()):
    """The colour bar with its ticks, drawn once per (scale, unit, region, yield marks) and pasted
    each frame."""
    from PIL import Image
    x0, y0, x1, y1 = rect
    im = Image.new("RGBA", (x1 - x0, y1 - y0), (0, 0, 0, 0))
    _colourbar(ImageDraw.Draw(im), (fmax, unit), x1 - x0, y1 - y0, font(s), marks)
    return im, (x0, y0)


def _colourbar(d, spec, w, h, f, marks=()):
    fmax, unit = spec
    bx0 = int(w * 0.18)
    bx1 = bx0 + max(12, int(w * 0.18))
    by0, by1 = int(f.size * 2.2), int(h - f.size * 1.2)
    cols = colour_table(max(2, by1 - by0))
    for k, c in enumerate(cols):             # bottom = −fmax, top = +fmax
        y = by1 - k
        d.line([(bx0, y), (bx1, y)], fill=c)
    d.rectangle([bx0, by0, bx1, by1], outline=(60, 60, 60))
    d.text((bx0 - 4, by0 - f.size * 1.7), f"N [{unit}]", fill=(20, 20, 20), font=f)
    for frac in (-1, -0.5, 0, 0.5, 1):
        y = by1 - (frac + 1) / 2 * (by1 - by0)
        v = frac * fmax / UNITS[unit]
        txt = "0" if frac == 0 else f"{v:+.3g}"
        d.line([(bx1, y), (bx1 + 4, y)], fill=(60, 60, 60))
        d.text((bx1 + 6, y - f.size * 0.6), txt, fill=(20, 20, 20), font=f)
    for m in marks:                          # the yield forces within the scale: orange ticks
        y = by1 - (m / fmax + 1) / 2 * (by1 - by0)
        d.line([(max(bx0 - 6, 0), y), (bx1, y)], fill=YIELD_HALO, width=3)
