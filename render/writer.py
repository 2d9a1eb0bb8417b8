"""Frame writers: numbered PNGs and a GIF with ONE shared palette (FACTS.md: fast and small;
per-frame quantising is ~8× slower). Files are written to a temporary name and renamed, so an
error never leaves half a file."""
import os
import tempfile

from PIL import Image

from .frame import (COMPRESSION, DISC_FILL, GHOST, LOAD, NEUTRAL, NODE, REACTION, TENSION,
                    YIELD_HALO, BUCKLE_HALO, colour_table)


def shared_palette():
    """A 256-colour palette: the force map, greys, and the annotation colours."""
    cols = [(255, 255, 255), (0, 0, 0), NODE, GHOST, NEUTRAL, TENSION, COMPRESSION, LOAD,
            REACTION, YIELD_HALO, BUCKLE_HALO, DISC_FILL, (255, 220, 160), (200, 230, 200), (230, 200, 235)]
    cols += colour_table(96)
    grey = 256 - len(cols)
    cols += [(int(255 * k / (grey - 1)),) * 3 for k in range(grey)]
    pal = Image.new("P", (1, 1))
    pal.putpalette([c for rgb in cols[:256] for c in rgb])
    return pal


class GifWriter:
    def __init__(self, path, fps=20):
        self.path, self.fps = path, fps
        self.frames = []
        self.palette = shared_palette()

    def add(self, image):
        self.frames.append(image.convert("RGB").quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self):
        if not self.frames:
            raise ValueError("no frames to write")
        folder = os.path.dirname(os.path.abspath(self.path))
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".gif")
        os.close(fd)
        try:
            self.frames[0].save(tmp, format="GIF", save_all=True, append_images=self.frames[1:],
                                duration=int(round(1000 / self.fps)), loop=0, optimize=False)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, self.path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


class PngWriter:
    def __init__(self, folder, prefix="frame_"):
        os.makedirs(folder, exist_ok=True)
        self.folder, self.prefix, self.count = folder, prefix, 0

    def add(self, image):
        path = os.path.join(self.folder, f"{self.prefix}{self.count:04d}.png")
        tmp = path + ".tmp"
        image.save(tmp, format="PNG")
        os.replace(tmp, path)
        self.count += 1

    def close(self):
        pass
