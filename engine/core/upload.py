"""Field uploads in one kernel launch per dtype, instead of one `from_numpy` per field.

Taichi instantiates its `from_numpy` copy kernel for every field it fills: building a
simulation compiled ~35 of them, 2.2 s of a 3.1 s cold build (measured on pratt_bridge). A `Batch`
gathers (field, array) pairs and copies them with `_copy_in`, one kernel per dtype whose
template is the tuple of its fields: the same values, so the same bits as `from_numpy`.
"""
import numpy as np
import taichi as ti

_NP = {ti.f64: np.float64, ti.f32: np.float32, ti.i32: np.int32}


@ti.kernel
def _copy_in(scalars: ti.template(), vectors: ti.template(), buf: ti.types.ndarray(),
             offs: ti.types.ndarray()):
    """scalars[k] ← buf[offs[k] …]; then vectors[k] ← buf[offs[len(scalars) + k] …] (row-major)."""
    for k in ti.static(range(len(scalars))):
        f = ti.static(scalars[k])
        for i in range(f.shape[0]):
            f[i] = buf[offs[k] + i]
    for k in ti.static(range(len(vectors))):
        f = ti.static(vectors[k])
        for i in range(f.shape[0]):
            for c in ti.static(range(f.n)):
                f[i][c] = buf[offs[ti.static(len(scalars)) + k] + i * f.n + c]


class Batch:
    def __init__(self):
        self.items = []

    def put(self, field, array):
        """Queue `field.from_numpy(array)` (a 1D field of the array's length)."""
        a = np.asarray(array)
        if a.shape[:1] != tuple(field.shape):
            raise ValueError(f"upload: array of shape {a.shape} into a field of shape {field.shape}")
        self.items.append((field, a))

    def flush(self):
        groups = {}
        for field, a in self.items:
            groups.setdefault(field.dtype, []).append((field, a))
        for dtype, items in groups.items():
            npt = _NP[dtype]
            scal = [(f, a) for f, a in items if not isinstance(f, ti.MatrixField)]
            vec = [(f, a) for f, a in items if isinstance(f, ti.MatrixField)]
            parts, offs, off = [], [], 0
            for f, a in scal + vec:
                flat = np.ascontiguousarray(a, dtype=npt).reshape(-1)
                parts.append(flat)
                offs.append(off)
                off += flat.size
            _copy_in(tuple(f for f, _ in scal), tuple(f for f, _ in vec),
                     np.concatenate(parts), np.array(offs, np.int32))
        self.items = []
