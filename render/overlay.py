"""Text and annotations over a rendered frame (any backend): rod labels in the chosen unit,
load and reaction arrows with values, colour bar, title, time and legend. Pillow's built-in
font (`ImageFont.load_default(size=…)`) so no system fonts are needed."""
from functools import lru_cache

import numpy as np
from PIL import ImageDraw, ImageFont

from .frame import UNITS, colour_table


@lru_cache(maxsize=8)
def font(size):
    return ImageFont.load_default(size=size)


def draw_overlay(im, fr):
    d = ImageDraw.Draw(im)
    W, H = im.size
    s = max(11, int(round(min(W, H) / 36)))
    small, big = font(s), font(int(s * 1.35))
    for tail, head, rgb, txt, at_head in fr.arrows:
        _arrow(d, tail, head, rgb, width=max(2, s // 5))
        u = (head - tail) / max(np.hypot(*(head - tail)), 1e-9)
        box = d.textbbox((0, 0), txt, font=small)
        reach = 0.5 * abs(u[0]) * (box[2] - box[0]) + 0.5 * abs(u[1]) * (box[3] - box[1]) + 5
        spot = head + u * reach if at_head else tail - u * reach   # the end away from the node
        _text(d, spot, txt, small, rgb)
    for c, txt in fr.labels:
        _boxed(d, c, txt, small)
    if fr.title:
        tw = d.textlength(fr.title, font=big)
        d.text(((W - tw) / 2, s * 0.6), fr.title, fill=(20, 20, 20), font=big)
    if fr.subtitle:
        d.text((s * 0.6, s * 0.6), fr.subtitle, fill=(60, 60, 60), font=small)
    if fr.legend:
        d.text((s * 0.6, H - s * 1.6), fr.legend, fill=(60, 60, 60), font=font(max(10, s - 2)))
    if fr.colourbar:
        bar, pos = _colourbar_image(fr.colourbar[0], fr.colourbar[1], W, H, s)
        im.paste(bar, pos, bar)
    return im


def _arrow(d, tail, head, rgb, width):
    d.line([tuple(tail), tuple(head)], fill=rgb, width=width)
    v = head - tail
    L = float(np.hypot(*v))
    if L <= 0:
        return
    u = v / L
    n = np.array([-u[1], u[0]])
    hl = min(12 + width, 0.5 * L)
    base = head - u * hl
    d.polygon([tuple(head), tuple(base + n * hl * 0.45), tuple(base - n * hl * 0.45)], fill=rgb)


def _text(d, c, txt, f, rgb):
    box = d.textbbox((0, 0), txt, font=f)
    w, h = box[2] - box[0], box[3] - box[1]
    d.text((c[0] - w / 2, c[1] - h / 2 - box[1]), txt, fill=rgb, font=f)


def _boxed(d, c, txt, f):
    box = d.textbbox((0, 0), txt, font=f)
    w, h = box[2] - box[0], box[3] - box[1]
    x0, y0 = c[0] - w / 2 - 3, c[1] - h / 2 - 3
    d.rounded_rectangle([x0, y0, x0 + w + 6, y0 + h + 6], radius=3, fill=(255, 255, 255),
                        outline=(120, 120, 120))
    d.text((x0 + 3, y0 + 3 - box[1]), txt, fill=(10, 10, 10), font=f)


@lru_cache(maxsize=16)
def _colourbar_image(fmax, unit, W, H, s):
    """The colour bar with its ticks, drawn once per (scale, unit, size) and pasted each frame."""
    from PIL import Image
    im = Image.new("RGBA", (W, H), (0, 0, 0, 0))
    _colourbar(ImageDraw.Draw(im), (fmax, unit), W, H, font(s))
    box = im.getbbox() or (0, 0, 1, 1)
    return im.crop(box), box[:2]


def _colourbar(d, spec, W, H, f):
    fmax, unit = spec
    x0, x1 = W - 80, W - 60
    y0, y1 = int(H * 0.14), int(H * 0.80)
    cols = colour_table(max(2, y1 - y0))
    for k, c in enumerate(cols):             # bottom = −fmax, top = +fmax
        y = y1 - k
        d.line([(x0, y), (x1, y)], fill=c)
    d.rectangle([x0, y0, x1, y1], outline=(60, 60, 60))
    d.text((x0 - 6, y0 - f.size * 1.5), f"N [{unit}]", fill=(20, 20, 20), font=f)
    for frac in (-1, -0.5, 0, 0.5, 1):
        y = y1 - (frac + 1) / 2 * (y1 - y0)
        v = frac * fmax / UNITS[unit]
        txt = "0" if frac == 0 else f"{v:+.3g}"
        d.line([(x1, y), (x1 + 4, y)], fill=(60, 60, 60))
        d.text((x1 + 6, y - f.size * 0.6), txt, fill=(20, 20, 20), font=f)
