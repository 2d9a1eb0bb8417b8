"""Software backend: rasterises a Frame's geometry with Pillow (no GPU, no display, no Vulkan)."""
from PIL import Image, ImageDraw

from .frame import GHOST, NODE, halo_colour


def draw_geometry(fr, image=None):
    """Returns an RGB Pillow image with the frame's geometry (no text)."""
    im = image or Image.new("RGB", (fr.width, fr.height), (255, 255, 255))
    d = ImageDraw.Draw(im)
    for p0, p1 in fr.ghost:
        d.line([tuple(p0), tuple(p1)], fill=GHOST, width=2)
    for p0, p1, rgb, w, halo in fr.rods:         # halos first, under every rod
        if halo:
            d.line([tuple(p0), tuple(p1)], fill=halo_colour(halo), width=w + (4 if halo == 1 else 8))
    for p0, p1, rgb, w, halo in fr.rods:
        d.line([tuple(p0), tuple(p1)], fill=rgb, width=w)
    for pts, wheels in fr.supports:
        d.polygon([tuple(p) for p in pts], fill=(255, 255, 255), outline=NODE, width=2)
        for c, r in wheels:
            d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], outline=NODE, width=2)
    for c, r, rgb in fr.discs:
        d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=rgb, outline=NODE,
                  width=1 if r < 6 else 2)
    for c, r in fr.nodes:
        d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=NODE)
    return im
