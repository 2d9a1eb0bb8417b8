"""Software backend: rasterises a Frame's geometry with Pillow (no GPU, no display, no Vulkan)."""
from PIL import Image, ImageDraw

from .frame import BUCKLE_HALO, GHOST, NODE, WALL, YIELD_HALO, halo_colour


def draw_geometry(fr, image=None):
    """Returns an RGB Pillow image with the frame's geometry (no text)."""
    im = image or Image.new("RGB", (fr.width, fr.height), (255, 255, 255))
    d = ImageDraw.Draw(im)
    for p0, p1 in fr.walls:
        d.line([tuple(p0), tuple(p1)], fill=WALL, width=3)
    for p0, p1 in fr.ghost:
        d.line([tuple(p0), tuple(p1)], fill=GHOST, width=2)
    slots = fr.support_slots if fr.depth_order and fr.rods and fr.supports else None
    if fr.depth_order:                      # depth order (3D): a rod's halo just under it
        for k, (p0, p1, rgb, w, halo) in enumerate(fr.rods):
            for s in ([s for s, at in enumerate(slots) if at == k] if slots else ()):
                _support(d, *fr.supports[s])     # a support amid the rods, at its depth
            if halo:
                d.line([tuple(p0), tuple(p1)], fill=halo_colour(halo), width=w + (4 if halo == 1 else 8))
            d.line([tuple(p0), tuple(p1)], fill=rgb, width=w)
    else:
        for p0, p1, rgb, w, halo in fr.rods:     # halos first, under every rod
            if halo:
                d.line([tuple(p0), tuple(p1)], fill=halo_colour(halo), width=w + (4 if halo == 1 else 8))
        for p0, p1, rgb, w, halo in fr.rods:
            d.line([tuple(p0), tuple(p1)], fill=rgb, width=w)
    for s, (pts, wheels) in enumerate(fr.supports):
        if slots is None or slots[s] >= len(fr.rods):
            _support(d, pts, wheels)
    for c, r, rgb in fr.discs:
        d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=rgb, outline=NODE,
                  width=1 if r < 6 else 2)
    for c, r in fr.nodes:
        d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=NODE)
    return im


def _support(d, pts, wheels):
    # fill, then the outline as a closed line (polygon(width=2) builds a frame-sized mask each call)
    q = [tuple(p) for p in pts]
    d.polygon(q, fill=(255, 255, 255))
    d.line(q + [q[0]], fill=NODE, width=2, joint="curve")
    for c, r in wheels:
        d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], outline=NODE, width=2)


def draw_arrays(fr, image=None):
    """The array geometry of a dense frame (`fr.arrays`, build_frame(vector=True)) rasterised with
    NumPy: every rod's pixels stamped at once (ghost, then halos, then rods, then dots; later
    writes win). ~O(pixels drawn); no per-rod Python call."""
    import numpy as np
    W, H = fr.width, fr.height
    img = np.full((H, W, 3), 255, np.uint8) if image is None else np.array(image.convert("RGB"))
    A = fr.arrays
    if len(A["ghost0"]):
        _lines(img, A["ghost0"], A["ghost1"], np.tile(GHOST, (len(A["ghost0"]), 1)), np.full(len(A["ghost0"]), 2))
    halo = A["halo"] > 0
    if halo.any():
        code = A["halo"][halo]
        _lines(img, A["p0"][halo], A["p1"][halo],
               np.where((code == 3)[:, None], np.array(BUCKLE_HALO), np.array(YIELD_HALO)),
               A["width"][halo] + np.where(A["halo"][halo] == 2, 8, 4))
    if len(A["p0"]):
        _lines(img, A["p0"], A["p1"], A["colour"], A["width"])
    if len(A["dots_c"]):
        _dots(img, A["dots_c"], A["dots_r"], A["dots_col"])
    return Image.fromarray(img, "RGB")


def _lines(img, p0, p1, cols, widths, chunk=2_000_000):
    import numpy as np
    H, W = img.shape[:2]
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    cols = np.asarray(cols, np.uint8)
    widths = np.maximum(np.asarray(widths, int), 1)
    # clip to the frame roughly: rods wholly outside are skipped
    inside = ~(((p0[:, 0] < 0) & (p1[:, 0] < 0)) | ((p0[:, 0] >= W) & (p1[:, 0] >= W)) |
               ((p0[:, 1] < 0) & (p1[:, 1] < 0)) | ((p0[:, 1] >= H) & (p1[:, 1] >= H)))
    flat = img.reshape(-1, 3)
    for w in np.unique(widths):
        sel = np.flatnonzero((widths == w) & inside)
        if not len(sel):
            continue
        off = (np.arange(w) - w // 2).astype(np.int32)
        d = p1[sel] - p0[sel]
        steep = np.abs(d[:, 1]) > np.abs(d[:, 0])        # thickness across the line's minor axis
        n = (np.ceil(np.abs(d).max(axis=1)).astype(np.int64) + 1).clip(1, 4 * (W + H))
        cum = np.cumsum(n * w)
        cuts = np.searchsorted(cum, np.arange(chunk, int(cum[-1]), chunk), side="right")
        edges = np.unique(np.concatenate([[0], cuts, [len(sel)]]))
        P0, C = p0[sel], cols[sel]
        for lo, hi in zip(edges[:-1], edges[1:]):
            nn = n[lo:hi]
            rod = np.repeat(np.arange(lo, hi), nn)
            first = np.repeat(np.cumsum(nn) - nn, nn)
            t = (np.arange(int(nn.sum())) - first) / np.maximum(np.repeat(nn, nn) - 1, 1)
            px = np.rint(P0[rod, 0] + t * d[rod, 0]).astype(np.int32)
            py = np.rint(P0[rod, 1] + t * d[rod, 1]).astype(np.int32)
            st = steep[rod]
            x = (px[:, None] + np.where(st[:, None], off[None], 0)).ravel()
            y = (py[:, None] + np.where(st[:, None], 0, off[None])).ravel()
            c = np.repeat(rod, w)
            ok = (x >= 0) & (x < W) & (y >= 0) & (y < H)
            flat[(y[ok] * W + x[ok])] = C[c[ok]]


def _dots(img, centres, radii, cols):
    import numpy as np
    H, W = img.shape[:2]
    centres = np.asarray(centres, float)
    radii = np.asarray(radii, float)
    cols = np.asarray(cols, np.uint8)
    rq = np.round(radii * 2) / 2
    for r in np.unique(rq):
        sel = np.flatnonzero(rq == r)
        ir = int(np.ceil(r))
        g = np.arange(-ir, ir + 1)
        oy, ox = [a.ravel() for a in np.meshgrid(g, g, indexing="ij")]
        keep = ox ** 2 + oy ** 2 <= r * r + 0.25
        ox, oy = ox[keep], oy[keep]
        cx = np.rint(centres[sel, 0]).astype(np.int64)
        cy = np.rint(centres[sel, 1]).astype(np.int64)
        x = (cx[:, None] + ox[None]).ravel()
        y = (cy[:, None] + oy[None]).ravel()
        c = np.repeat(sel, len(ox))
        ok = (x >= 0) & (x < W) & (y >= 0) & (y < H)
        img[y[ok], x[ok]] = cols[c[ok]]
