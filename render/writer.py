"""Frame writers: numbered PNGs and a GIF with ONE shared palette (FACTS.md: fast and small;
per-frame quantising is ~8× slower). Files are written to a temporary name, fsynced and renamed,
so an error never leaves half a file, nor an interrupt a partial frame set (the temporaries are
registered in engine/run/result.py and removed on SIGINT/SIGTERM)."""
import os
import re
import shutil

from PIL import Image

from engine.run.result import atomic_path, forget_temp, fsync_path, new_temp

from .beams_draw import DIAGRAM
from .frame import (COMPRESSION, DISC_FILL, GHOST, LOAD, NEUTRAL, NODE, REACTION, TENSION,
                    YIELD_HALO, BUCKLE_HALO, colour_table)


def shared_palette():
    """A 256-colour palette: the force map, greys, and the annotation colours (a colour drawn but
    missing here is quantised to its nearest entry: the moment diagram's brown became the
    tension red in every frame GIF)."""
    cols = [(255, 255, 255), (0, 0, 0), NODE, GHOST, NEUTRAL, TENSION, COMPRESSION, LOAD,
            REACTION, YIELD_HALO, BUCKLE_HALO, DISC_FILL, DIAGRAM, (255, 220, 160), (200, 230, 200),
            (230, 200, 235)]
    cols += colour_table(96)
    grey = 256 - len(cols)
    cols += [(int(255 * k / (grey - 1)),) * 3 for k in range(grey)]
    pal = Image.new("P", (1, 1))
    pal.putpalette([c for rgb in cols[:256] for c in rgb])
    return pal


def save_png(picture, path, dpi=100):
    """One PNG, atomically: a PIL image, or a matplotlib figure at `dpi`."""
    with atomic_path(path) as tmp:
        if hasattr(picture, "savefig"):
            picture.savefig(tmp, format="png", dpi=dpi)
        else:
            picture.save(tmp, format="PNG")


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
        with atomic_path(self.path) as tmp:
            self.frames[0].save(tmp, format="GIF", save_all=True, append_images=self.frames[1:],
                                duration=int(round(1000 / self.fps)), loop=0, optimize=False)

    def abort(self):
        self.frames = []


FRAME_NAME = re.compile(r"^frame_\d{4,}\.png$")


class PngWriter:
    """Numbered PNGs, written into a temporary sibling folder and moved into `folder` at close:
    an interrupted render leaves no partial frame set. Frames of an earlier run in `folder`
    (frame_NNNN.png, nothing else) are removed when the writer starts; `stale` says how many."""

    def __init__(self, folder, prefix="frame_"):
        self.folder, self.prefix, self.count = folder, prefix, 0
        self.stale = 0
        if os.path.isdir(folder):
            for name in os.listdir(folder):
                if FRAME_NAME.match(name):
                    os.unlink(os.path.join(folder, name))
                    self.stale += 1
        self.tmp = new_temp(folder.rstrip("/\\") or folder, folder=True)

    def add(self, image):
        image.save(os.path.join(self.tmp, f"{self.prefix}{self.count:04d}.png"), format="PNG")
        self.count += 1

    def close(self):
        os.makedirs(self.folder, exist_ok=True)
        for k in range(self.count):
            name = f"{self.prefix}{k:04d}.png"
            os.replace(os.path.join(self.tmp, name), os.path.join(self.folder, name))
        fsync_path(self.folder)
        self.abort()

    def abort(self):
        shutil.rmtree(self.tmp, ignore_errors=True)
        forget_temp(self.tmp)
