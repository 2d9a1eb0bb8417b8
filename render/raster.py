"""A small Taichi rasteriser for large scenes (the software backend's fast path): thick lines and
filled dots drawn into an RGB field by one parallel loop over the primitives. No Vulkan, no
display. Where primitives overlap, which one is on top is not fixed (parallel writes); halos and
the ghost are drawn in earlier passes, so they always lie underneath."""
import numpy as np
import taichi as ti
from PIL import Image

from .frame import BUCKLE_HALO, GHOST, YIELD_HALO


@ti.data_oriented
class Raster:
    def __init__(self, width, height, capacity):
        self.W, self.H = width, height
        self.cap = capacity
        self.img = ti.Vector.field(3, ti.u8, shape=(height, width))   # row 0 = top
        self.a = ti.Vector.field(2, ti.f32, shape=capacity)
        self.b = ti.Vector.field(2, ti.f32, shape=capacity)
        self.col = ti.Vector.field(3, ti.u8, shape=capacity)
        self.w = ti.field(ti.i32, shape=capacity)

    @ti.kernel
    def _clear(self):
        for y, x in self.img:
            self.img[y, x] = ti.Vector([255, 255, 255], ti.u8)

    @ti.kernel
    def _lines(self, n: ti.i32):
        for r in range(n):
            a, b = self.a[r], self.b[r]
            d = b - a
            steps = ti.cast(ti.max(ti.abs(d[0]), ti.abs(d[1])), ti.i32) + 1
            hw = self.w[r] // 2
            for k in range(steps + 1):
                p = a + d * (k / steps)
                cx, cy = ti.cast(ti.round(p[0]), ti.i32), ti.cast(ti.round(p[1]), ti.i32)
                for oy in range(-hw, self.w[r] - hw):
                    for ox in range(-hw, self.w[r] - hw):
                        x, y = cx + ox, cy + oy
                        if 0 <= x < self.W and 0 <= y < self.H:
                            self.img[y, x] = self.col[r]

    @ti.kernel
    def _dots(self, n: ti.i32):
        for r in range(n):
            c = self.a[r]
            rad = self.b[r][0]
            ir = ti.cast(ti.ceil(rad), ti.i32)
            cx, cy = ti.cast(ti.round(c[0]), ti.i32), ti.cast(ti.round(c[1]), ti.i32)
            for oy in range(-ir, ir + 1):
                for ox in range(-ir, ir + 1):
                    if ox * ox + oy * oy <= rad * rad:
                        x, y = cx + ox, cy + oy
                        if 0 <= x < self.W and 0 <= y < self.H:
                            self.img[y, x] = self.col[r]

    def _grow(self, n):
        if n > self.cap:
            self.__init__(self.W, self.H, int(n * 1.5))

    def _load(self, p0, p1, cols, widths):
        n = len(p0)
        pad = lambda x, shape, dt: np.concatenate([x.astype(dt), np.zeros((self.cap - n,) + shape, dt)])
        self.a.from_numpy(pad(np.asarray(p0), (2,), np.float32))
        self.b.from_numpy(pad(np.asarray(p1), (2,), np.float32))
        self.col.from_numpy(pad(np.asarray(cols), (3,), np.uint8))
        self.w.from_numpy(pad(np.asarray(widths), (), np.int32))
        return n

    def draw(self, fr):
        """Rasterise the frame's array geometry (`fr.arrays`, from build_frame(vector=True))."""
        A = fr.arrays
        self._grow(max(len(A["p0"]), len(A["dots_c"]), 1))
        self._clear()
        if len(A["ghost0"]):
            n = self._load(A["ghost0"], A["ghost1"], np.tile(GHOST, (len(A["ghost0"]), 1)),
                           np.full(len(A["ghost0"]), 2))
            self._lines(n)
        halo = A["halo"] > 0
        if halo.any():
            code = A["halo"][halo]
            cols = np.where((code == 3)[:, None], np.array(BUCKLE_HALO), np.array(YIELD_HALO))
            n = self._load(A["p0"][halo], A["p1"][halo], cols, A["width"][halo] + np.where(code >= 2, 8, 4))
            self._lines(n)
        if len(A["p0"]):
            self._lines(self._load(A["p0"], A["p1"], A["colour"], A["width"]))
        if len(A["dots_c"]):
            radii = np.stack([A["dots_r"], np.zeros(len(A["dots_r"]))], axis=1)
            self._dots(self._load(A["dots_c"], radii, A["dots_col"], np.ones(len(A["dots_r"]))))
        return Image.fromarray(self.img.to_numpy(), "RGB")
