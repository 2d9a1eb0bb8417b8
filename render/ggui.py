"""GGUI backend: draws a Frame's geometry on a Taichi GGUI canvas (offscreen, or the
interactive window's) and captures it as an image. Needs Vulkan (Mesa lavapipe works on CPU
machines: `taichi._lib.core.with_vulkan()`). FACTS.md: one window per process; one capture per
frame; an offscreen window must never `show()`."""
import numpy as np
from PIL import Image

from .frame import GHOST, NODE, WALL, halo_colour


def vulkan_available():
    try:
        from taichi._lib import core
        return bool(core.with_vulkan())
    except Exception:
        return False


class GguiCanvas:
    """Fixed-capacity vertex fields; unused slots are parked off-screen."""

    def __init__(self, width, height, window=None, capacity=4096):
        import taichi as ti
        self.ti = ti
        self.width, self.height = width, height
        self.window = window or ti.ui.Window("FPM Studio", (width, height), show_window=False, vsync=False)
        self.canvas = self.window.get_canvas()
        self.cap = 0
        self._alloc(capacity)

    def _alloc(self, cap):
        ti = self.ti
        self.cap = cap
        V = lambda n: ti.Vector.field(2, ti.f32, shape=n)
        C = lambda n: ti.Vector.field(3, ti.f32, shape=n)
        self.lines = {k: (V(2 * cap), C(2 * cap)) for k in ("wall", "ghost", "halo", "rod", "rod_wide")}
        self.tri_v, self.tri_c = V(3 * cap), C(3 * cap)
        self.circ_c, self.circ_col, self.circ_r = V(2 * cap), C(2 * cap), ti.field(ti.f32, shape=2 * cap)

    def _norm(self, p):
        p = np.asarray(p, np.float32).reshape(-1, 2)
        return np.stack([p[:, 0] / self.width, 1.0 - p[:, 1] / self.height], axis=1)

    def _put_lines(self, key, segs, rgb_list):
        verts, cols = self.lines[key]
        n = 2 * self.cap
        v = np.full((n, 2), -10.0, np.float32)
        c = np.zeros((n, 3), np.float32)
        if segs:
            pts = self._norm(np.array(segs).reshape(-1, 2))
            v[: len(pts)] = pts
            c[: len(pts)] = np.repeat(np.asarray(rgb_list, np.float32) / 255.0, 2, axis=0)
        verts.from_numpy(v)
        cols.from_numpy(c)
        return verts, cols

    def draw(self, fr):
        need = max(len(fr.rods), len(fr.ghost), len(fr.supports) * 3 + 1,
                   len(fr.discs) + len(fr.nodes) + 4 * len(fr.supports))
        if need > self.cap:
            self._alloc(int(need * 1.5) + 16)
        cv = self.canvas
        cv.set_background_color((1.0, 1.0, 1.0))
        h = float(self.height)
        haloed = [r for r in fr.rods if r[4]]
        groups = [("wall", [(a, b) for a, b in fr.walls], [WALL] * len(fr.walls), 3),
                  ("ghost", [(a, b) for a, b in fr.ghost], [GHOST] * len(fr.ghost), 2),
                  ("halo", [(a, b) for a, b, *_ in haloed], [halo_colour(r[4]) for r in haloed],
                   max([r[3] for r in haloed], default=2) + 6)]
        normal = [r for r in fr.rods if r[4] < 2]
        wide = [r for r in fr.rods if r[4] >= 2]
        groups.append(("rod", [(a, b) for a, b, *_ in normal], [r[2] for r in normal],
                       max([r[3] for r in normal], default=2)))
        groups.append(("rod_wide", [(a, b) for a, b, *_ in wide], [r[2] for r in wide],
                       max([r[3] for r in wide], default=2)))
        for key, segs, cols, w in groups:
            if segs:
                v, c = self._put_lines(key, segs, cols)
                cv.lines(v, width=w / h, per_vertex_color=c)
        if fr.supports:
            n = 3 * self.cap
            tv = np.full((n, 2), -10.0, np.float32)
            pts = self._norm(np.concatenate([np.asarray(p) for p, _ in fr.supports]))
            tv[: len(pts)] = pts
            self.tri_v.from_numpy(tv)
            self.tri_c.from_numpy(np.full((n, 3), 0.35, np.float32))
            cv.triangles(self.tri_v, per_vertex_color=self.tri_c)
        circles = [(c, r, rgb) for c, r, rgb in fr.discs] + [(c, r, NODE) for c, r in fr.nodes]
        circles += [(c, r, NODE) for _, wheels in fr.supports for c, r in wheels]
        if circles:
            n = 2 * self.cap
            cc = np.full((n, 2), -10.0, np.float32)
            col = np.zeros((n, 3), np.float32)
            rad = np.zeros(n, np.float32)
            cc[: len(circles)] = self._norm(np.array([c for c, _, _ in circles]))
            col[: len(circles)] = np.array([rgb for *_, rgb in circles], np.float32) / 255.0
            rad[: len(circles)] = [r / self.height for _, r, _ in circles]   # radius: fraction of the height
            self.circ_c.from_numpy(cc)
            self.circ_col.from_numpy(col)
            self.circ_r.from_numpy(rad)
            cv.circles(self.circ_c, radius=1.0, per_vertex_color=self.circ_col, per_vertex_radius=self.circ_r)

    def capture(self):
        """The offscreen frame as an RGB Pillow image (one capture per frame)."""
        buf = self.window.get_image_buffer_as_numpy()        # (W, H, 4) float, y up
        rgb = np.clip(np.transpose(buf[:, :, :3], (1, 0, 2))[::-1] * 255.0, 0, 255).astype(np.uint8)
        return Image.fromarray(np.ascontiguousarray(rgb), "RGB")
