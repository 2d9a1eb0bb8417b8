"""Field uploads and readbacks in one kernel launch, instead of one `from_numpy` / `to_numpy` per field.

Taichi instantiates its `from_numpy` / `to_numpy` / `fill` kernels for every field they touch:
building a simulation compiled ~35 of them, 2.2 s of a 3.1 s cold build (measured on
pratt_bridge). Even from the warm offline cache each distinct kernel costs its AST transform and
the load of its compiled module (~15–20 ms for the smallest, more for each offloaded task it
holds), so the number of distinct kernels, and of the tasks in them, is what a window waits for
before its first frame.

A `Batch` gathers (field, array) pairs and copies them with `_copy_in`: one kernel for all of
them (whatever their dtypes), one parallel loop (one task) over the longest field, the arrays
packed into one buffer per dtype. `read(fields)` copies fields out the same way (`_copy_out`).
Values are copied, never computed: the same bits as `from_numpy` / `to_numpy`.
"""
import numpy as np
import taichi as ti

_NP = {ti.f64: np.float64, ti.f32: np.float32, ti.i32: np.int32}
_BUF = {ti.f64: 0, ti.f32: 1, ti.i32: 2}            # which of the three buffers a dtype uses


CHUNK = 16    # fields per inner static loop (Taichi warns when one loop unrolls more than 32)


def _chunks(t):
    return tuple(tuple(t[i:i + CHUNK]) for i in range(0, len(t), CHUNK))


def _spec(fields):
    """Per field (buffer index, components: 0 for a scalar field, offset slot), a kernel template."""
    out = []
    for k, f in enumerate(fields):
        if f.dtype not in _BUF:
            raise TypeError(f"upload: no buffer for a field of dtype {f.dtype}")
        if isinstance(f, ti.MatrixField):
            if f.m != 1:
                raise TypeError("upload: vector fields only (n × 1)")
            out.append((_BUF[f.dtype], f.n, k))
        else:
            out.append((_BUF[f.dtype], 0, k))
    return tuple(out)


@ti.kernel
def _copy_in(fields: ti.template(), spec: ti.template(), n: ti.i32, b0: ti.types.ndarray(),
             b1: ti.types.ndarray(), b2: ti.types.ndarray(), offs: ti.types.ndarray()):
    """fields[k] ← buffer spec[k][0] from offs[k] on (row-major), every field in one loop
    (fields and spec in chunks of CHUNK)."""
    for i in range(n):
        for h in ti.static(range(len(fields))):
            for k in ti.static(range(len(fields[h]))):
                f = ti.static(fields[h][k])
                w, c, o = ti.static(spec[h][k][0], spec[h][k][1], spec[h][k][2])
                if i < ti.static(f.shape[0]):
                    if ti.static(c == 0):
                        if ti.static(w == 0):
                            f[i] = b0[offs[o] + i]
                        elif ti.static(w == 1):
                            f[i] = b1[offs[o] + i]
                        else:
                            f[i] = b2[offs[o] + i]
                    else:
                        for q in ti.static(range(c)):
                            if ti.static(w == 0):
                                f[i][q] = b0[offs[o] + i * c + q]
                            elif ti.static(w == 1):
                                f[i][q] = b1[offs[o] + i * c + q]
                            else:
                                f[i][q] = b2[offs[o] + i * c + q]


@ti.kernel
def _copy_out(fields: ti.template(), spec: ti.template(), n: ti.i32, b0: ti.types.ndarray(),
              b1: ti.types.ndarray(), b2: ti.types.ndarray(), offs: ti.types.ndarray(), want: ti.i32):
    """buffer spec[k][0] from offs[k] on ← fields[k] (row-major), every field whose bit k is set
    in `want`, in one loop."""
    for i in range(n):
        for h in ti.static(range(len(fields))):
            for k in ti.static(range(len(fields[h]))):
                f = ti.static(fields[h][k])
                w, c, o = ti.static(spec[h][k][0], spec[h][k][1], spec[h][k][2])
                if i < ti.static(f.shape[0]) and (want >> o) & 1:
                    if ti.static(c == 0):
                        if ti.static(w == 0):
                            b0[offs[o] + i] = f[i]
                        elif ti.static(w == 1):
                            b1[offs[o] + i] = f[i]
                        else:
                            b2[offs[o] + i] = f[i]
                    else:
                        for q in ti.static(range(c)):
                            if ti.static(w == 0):
                                b0[offs[o] + i * c + q] = f[i][q]
                            elif ti.static(w == 1):
                                b1[offs[o] + i * c + q] = f[i][q]
                            else:
                                b2[offs[o] + i * c + q] = f[i][q]


def _layout(fields, spec, mask=None):
    """(offsets into each field's buffer, sizes of the three buffers); fields off in `mask` take
    no room."""
    offs, size = [], [0, 0, 0]
    for k, (f, (w, c, _)) in enumerate(zip(fields, spec)):
        offs.append(size[w])
        if mask is None or mask[k]:
            size[w] += f.shape[0] * max(c, 1)
    return np.array(offs, np.int32), size


_DT = (np.float64, np.float32, np.int32)


class Batch:
    """Queued uploads; `skip_zeros`: leave out the arrays whose bytes are all zero (for fields
    just allocated, which Taichi fills with zeros: −0.0 is copied)."""

    def __init__(self, skip_zeros=False):
        self.items = []
        self.skip_zeros = skip_zeros

    def put(self, field, array):
        """Queue `field.from_numpy(array)` (a 1D field of the array's length)."""
        a = np.asarray(array)
        if a.shape[:1] != tuple(field.shape):
            raise ValueError(f"upload: array of shape {a.shape} into a field of shape {field.shape}")
        self.items.append((field, a))

    def flush(self):
        items = [(f, np.ascontiguousarray(a, dtype=_NP[f.dtype])) for f, a in self.items]
        if self.skip_zeros:
            items = [(f, a) for f, a in items if a.view(np.uint8).any()]
        self.items = items
        if not self.items:
            return
        fields = tuple(f for f, _ in self.items)
        spec = _spec(fields)
        offs, size = _layout(fields, spec)
        bufs = [np.empty(max(s, 1), dt) for s, dt in zip(size, _DT)]
        for (f, a), (w, c, _), o in zip(self.items, spec, offs):
            flat = a.reshape(-1)
            if flat.size != f.shape[0] * max(c, 1):
                raise ValueError(f"upload: {flat.size} values for a field of {f.shape[0]} × {max(c, 1)}")
            bufs[w][o:o + flat.size] = flat
        _copy_in(_chunks(fields), _chunks(spec), max(f.shape[0] for f in fields), *bufs, offs)
        self.items = []


def read(fields, want=None):
    """[f.to_numpy() for f in fields] (the same arrays), copied out in one kernel launch; `want`:
    the indices of the fields to copy (None for the others). Callers that read different fields
    of one set pass the whole set and `want`: one kernel for all of them."""
    fields = tuple(fields)
    want = range(len(fields)) if want is None else sorted(set(want))
    if len(fields) > 31:
        raise ValueError("read: at most 31 fields")
    spec = _spec(fields)
    mask = [k in want for k in range(len(fields))]
    offs, size = _layout(fields, spec, mask)
    bufs = [np.empty(max(s, 1), dt) for s, dt in zip(size, _DT)]
    _copy_out(_chunks(fields), _chunks(spec), max(f.shape[0] for f in fields), *bufs, offs,
              sum(1 << k for k in want))
    out = []
    for f, (w, c, _), o, on in zip(fields, spec, offs, mask):
        n = f.shape[0] * max(c, 1)
        a = bufs[w][o:o + n]
        out.append((a.reshape(f.shape[0], c) if c else a) if on else None)
    return out
