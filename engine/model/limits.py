"""The limits every input goes through (docs/scene-format.md, docs/user-guide.md), beside the scene parser in `scene.py`.

One rule set for the scene file, its `view` hints, its `.npz` arrays and the command-line numbers:
finite, in range, sizes bounded before anything large is read or allocated. Each check fails with
the caller's one-line error (``ctx.fail(place, what)`` → ``file: place: what``).

The limits and how to raise them:
- a scene file of at most 5 MB (``FPM_MAX_SCENE_MB``); large models go into `arrays:` (.npz);
- at most 2,000,000 YAML values after alias expansion (an alias bomb is refused, not expanded);
- `.npz` arrays of at most 512 MiB in all, from their npy headers (``FPM_MAX_ARRAY_MB``);
- positions within 1e12 m of the origin (beyond, one ulp of f64 exceeds 0.1 mm);
- frames × pixels of an animation at most 1e9 (a GIF holds one byte per pixel of every frame);
- a run of at most 1e9 steps (``--max-steps N``).
"""
from __future__ import annotations

import math
import os
import re
import zipfile

import numpy as np
import yaml

MB = 1 << 20
MAX_SCENE_BYTES = 5 * MB
MAX_YAML_VALUES = 2_000_000
MAX_ARRAY_BYTES = 512 * MB
MAX_COORDINATE = 1e12           # [m]
MAX_FRAME_PIXELS = 10 ** 9      # frames × width × height
MAX_STEPS = 10 ** 9
SIZE_RANGE = (64, 8192)         # pixels per side
FPS_RANGE = (1, 100)
FRAMES_RANGE = (2, 2000)
MAX_TITLE = 200                 # characters
SCALE_RANGE = (1e-12, 1e12)     # displacement magnification


def limit_from_env(name, default_bytes):
    """A byte limit, raised (or lowered) by an environment variable in MB."""
    text = os.environ.get(name)
    if not text:
        return default_bytes
    try:
        v = float(text)
        if math.isfinite(v) and v > 0:
            return int(v * MB)
    except ValueError:
        pass
    return default_bytes


def _mb(n):
    return f"{n / MB:.1f} MB" if n < 1024 * MB else f"{n / (1024 * MB):.3g} GiB"


# -- YAML 1.2 core schema ------------------------------------------------------------------------
# PyYAML implements YAML 1.1: `on`/`yes`/`off` are booleans, `1:30` is 90 (base 60), `1e3` is text.
# This resolver table is the YAML 1.2 core schema: booleans true/false only, integers decimal,
# 0o octal and 0x hex, floats with optional exponent (`1e3`, `2.0E+8`), .inf/.nan, no base 60,
# no timestamps. Everything else is text.
_BASE = yaml.CSafeLoader if getattr(yaml, "__with_libyaml__", False) else yaml.SafeLoader


class Yaml12Loader(_BASE):
    """Safe loader (no Python objects) with the YAML 1.2 core schema's plain scalars."""


Yaml12Loader.yaml_implicit_resolvers = {}
for _tag, _regexp, _first in (
        ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
        ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
        ("tag:yaml.org,2002:int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", list("-+0123456789")),
        ("tag:yaml.org,2002:float",
         r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
         r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$", list("-+0123456789.")),
        ("tag:yaml.org,2002:merge", r"^(?:<<)$", ["<"])):
    Yaml12Loader.add_implicit_resolver(_tag, re.compile(_regexp), _first)


def _construct_int(loader, node):
    text = loader.construct_scalar(node).replace("_", "")
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    return int(text)    # decimal, leading zeros included (YAML 1.2: 010 is ten)


def _construct_float(loader, node):
    text = loader.construct_scalar(node).lower()
    if text.endswith("inf"):
        return -math.inf if text.startswith("-") else math.inf
    if text.endswith("nan"):
        return math.nan
    return float(text)


Yaml12Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
Yaml12Loader.add_constructor("tag:yaml.org,2002:float", _construct_float)


def expanded_size(node, limit):
    """The number of YAML values the document holds once aliases are expanded, counted on the
    node graph (shared nodes counted once per use, memoised): stops counting above `limit`."""
    memo, pending = {}, set()
    stack = [(node, False)]
    while stack:
        n, done = stack.pop()
        if id(n) in memo:
            continue
        if not done and id(n) in pending:
            return limit + 1            # an alias inside its own anchor: endless when expanded
        kids = []
        if isinstance(n, yaml.SequenceNode):
            kids = n.value
        elif isinstance(n, yaml.MappingNode):
            kids = [c for kv in n.value for c in kv]
        if done:
            memo[id(n)] = min(limit + 1, 1 + sum(memo[id(c)] for c in kids))
            pending.discard(id(n))
            continue
        pending.add(id(n))
        stack.append((n, True))
        stack.extend((c, False) for c in kids if id(c) not in memo)
    return memo[id(node)]


def read_scene_text(ctx, path):
    """The file's bytes, refused above the size limit before reading it all."""
    limit = limit_from_env("FPM_MAX_SCENE_MB", MAX_SCENE_BYTES)
    try:
        size = os.path.getsize(path)
        if size > limit:
            ctx.fail("", f"the scene file is {_mb(size)}, more than the {_mb(limit)} limit; put large "
                     "models into 'arrays:' (.npz), or raise the limit with FPM_MAX_SCENE_MB")
        with open(path, "rb") as fh:
            return fh.read(limit + 1)
    except OSError as e:
        ctx.fail("", f"cannot read the file ({e.strerror})")


def parse_yaml(ctx, text):
    """YAML text → Python data (YAML 1.2 core schema), aliases bounded, one-line errors."""
    limit = MAX_YAML_VALUES
    loader = Yaml12Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if expanded_size(node, limit) > limit:
            ctx.fail("", f"the YAML expands to more than {limit:,} values (aliases repeated "
                     "inside aliases); refused before expanding it")
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        ctx.fail(where, f"not valid YAML: {problem}")
    except RecursionError:
        ctx.fail("", "not a usable scene: nested too deeply")
    finally:
        loader.dispose()


# -- view hints ----------------------------------------------------------------------------------
def parse_size_text(v):
    """'800x500' or [800, 500] → (800, 500) or None when not of that form."""
    if isinstance(v, str):
        m = re.fullmatch(r"\s*(\d{1,6})\s*[xX×]\s*(\d{1,6})\s*", v)
        return (int(m.group(1)), int(m.group(2))) if m else None
    if isinstance(v, (list, tuple)) and len(v) == 2 and all(
            isinstance(c, int) and not isinstance(c, bool) for c in v):
        return int(v[0]), int(v[1])
    return None


def check_size(fail, place, v):
    wh = parse_size_text(v)
    lo, hi = SIZE_RANGE
    if wh is None:
        fail(place, f"expected WIDTHxHEIGHT in pixels like 800x500, got {_show(v)}")
    if not all(lo <= c <= hi for c in wh):
        fail(place, f"each side must be {lo}..{hi} pixels, got {wh[0]}x{wh[1]}")
    return wh


def check_frames_pixels(fail, place, frames, size):
    total = frames * size[0] * size[1]
    if total > MAX_FRAME_PIXELS:
        fail(place, f"{frames} frames of {size[0]}x{size[1]} pixels are {total:.3g} frame pixels, "
             f"more than the {MAX_FRAME_PIXELS:.0e} limit; use fewer frames or a smaller size")


def validate_view(ctx, view):
    """The scene's `view` hints, checked like every other number; returns a normalised copy
    (size as 'WxH', numbers as numbers)."""
    out = dict(view)
    if "scale" in view:
        out["scale"] = ctx.number(view["scale"], "view.scale", positive=True)
        in_range(ctx.fail, "view.scale", out["scale"], *SCALE_RANGE)
    if "force_unit" in view:
        ctx.string(view["force_unit"], "view.force_unit", ("N", "kN", "MN"))
    for key in ("labels", "ghost"):
        if key in view and not isinstance(view[key], bool):
            ctx.fail(f"view.{key}", f"expected true or false, got {_show(view[key])}")
    if "title" in view:
        t = view["title"]
        if isinstance(t, (int, float)) and not isinstance(t, bool):
            t = str(t)
        t = ctx.string(t, "view.title")
        if len(t) > MAX_TITLE or "\n" in t or "\r" in t:
            ctx.fail("view.title", f"expected one line of at most {MAX_TITLE} characters")
        out["title"] = t
    if "size" in view:
        w, h = check_size(ctx.fail, "view.size", view["size"])
        out["size"] = f"{w}x{h}"
    if "fps" in view:
        out["fps"] = ctx.integer(view["fps"], "view.fps", minimum=FPS_RANGE[0])
        in_range(ctx.fail, "view.fps", out["fps"], *FPS_RANGE)
    if "frames" in view:
        out["frames"] = ctx.integer(view["frames"], "view.frames", minimum=FRAMES_RANGE[0])
        in_range(ctx.fail, "view.frames", out["frames"], *FRAMES_RANGE)
        size = parse_size_text(out.get("size", "800x500"))
        check_frames_pixels(ctx.fail, "view.frames", out["frames"], size)
    if "camera" in view:
        out["camera"] = validate_camera(ctx, view["camera"])
    return out


CAMERA_KEYS = ("azimuth", "elevation", "distance", "orbit")


def validate_camera(ctx, cam):
    """`view.camera` of a 3D scene: `fit`, or {azimuth [deg], elevation [deg], distance [m] or
    fit, orbit [deg turned over an animation]}; returns a dict with every key (None = fit)."""
    out = {"azimuth": 30.0, "elevation": 20.0, "distance": None, "orbit": 0.0}
    if cam == "fit" or cam is None:
        return out
    ctx.mapping(cam, "view.camera")
    ctx.keys(cam, "view.camera", CAMERA_KEYS)
    for key in ("azimuth", "orbit"):
        if key in cam:
            out[key] = in_range(ctx.fail, f"view.camera.{key}", ctx.number(cam[key], f"view.camera.{key}"),
                                -3600.0, 3600.0)
    if "elevation" in cam:
        out["elevation"] = in_range(ctx.fail, "view.camera.elevation",
                                    ctx.number(cam["elevation"], "view.camera.elevation"), -89.0, 89.0)
    if cam.get("distance", "fit") != "fit":
        out["distance"] = in_range(ctx.fail, "view.camera.distance",
                                   ctx.number(cam["distance"], "view.camera.distance", positive=True),
                                   *SCALE_RANGE)
    return out


def in_range(fail, place, v, lo, hi):
    if not lo <= v <= hi:
        fail(place, f"must be between {lo:g} and {hi:g}, got {v:g}")
    return v


def _show(v):
    if isinstance(v, str):
        return f"text {v[:40]!r}"
    if isinstance(v, (dict, list)):
        return f"a {type(v).__name__}"
    return f"{v!r}"[:40]


# -- .npz arrays ---------------------------------------------------------------------------------
NPZ_KINDS = {"particle_pos": "f", "particle_vel": "f", "particle_mass": "f", "particle_radius": "f",
             "particle_support": "b", "rod_nodes": "i", "rod_material": "i"}


def arrays_path(ctx, name, scene_path):
    """The `arrays:` file, which must lie inside the scene file's folder."""
    if os.path.isabs(name) or name.startswith("~"):
        ctx.fail("arrays", f"'{name}' must be a path relative to the scene file's folder")
    folder = os.path.realpath(os.path.dirname(os.path.abspath(scene_path)) if scene_path else os.getcwd())
    full = os.path.realpath(os.path.join(folder, name))
    if os.path.commonpath([folder, full]) != folder:
        ctx.fail("arrays", f"'{name}' lies outside the scene file's folder; arrays must be beside "
                 "the scene or below it")
    return full


def read_npz(ctx, full, name):
    """{member: array} from a .npz, each checked from its npy header before it is read: no pickles,
    no object/complex/text/structured dtypes, the total declared bytes within the limit."""
    limit = limit_from_env("FPM_MAX_ARRAY_MB", MAX_ARRAY_BYTES)
    try:
        with open(full, "rb") as fh:
            head = fh.read(6)
    except OSError as e:
        ctx.fail("arrays", f"cannot read '{name}' ({e.strerror})")
    if head == b"\x93NUMPY":
        ctx.fail("arrays", f"'{name}' is a single .npy array, not a .npz archive (np.savez writes one)")
    try:
        zf = zipfile.ZipFile(full)
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        ctx.fail("arrays", f"'{name}' is not a readable .npz (zip) archive ({_first_line(e)})")
    with zf:
        headers, total = {}, 0
        for info in zf.infolist():
            key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            place = f"arrays.{key}"
            if key not in NPZ_KINDS:
                ctx.fail(place, f"unknown array '{key}' in '{name}'; allowed: {', '.join(NPZ_KINDS)}")
            try:
                with zf.open(info) as fp:
                    version = np.lib.format.read_magic(fp)
                    reader = {(1, 0): np.lib.format.read_array_header_1_0,
                              (2, 0): np.lib.format.read_array_header_2_0}.get(version)
                    if reader is None:
                        raise ValueError(f"npy format version {version} not supported")
                    shape, _, dtype = reader(fp)
            except Exception as e:      # truncated zip, bad CRC, not an npy member: one line
                ctx.fail(place, f"cannot read member '{info.filename}' of '{name}' ({_first_line(e)})")
            if dtype.hasobject or dtype.kind not in "biuf" or dtype.fields is not None:
                ctx.fail(place, f"'{info.filename}' in '{name}' has dtype {dtype}; expected "
                         + {"f": "real numbers", "b": "booleans", "i": "integers"}[NPZ_KINDS[key]])
            nbytes = math.prod(shape) * dtype.itemsize
            if nbytes > info.file_size:
                ctx.fail(place, f"'{info.filename}' in '{name}' declares {_mb(nbytes)} but holds "
                         f"{_mb(info.file_size)} (truncated)")
            total += nbytes
            if total > limit:
                ctx.fail(place, f"the arrays of '{name}' declare {_mb(total)} or more, above the "
                         f"{_mb(limit)} limit (refused before reading; FPM_MAX_ARRAY_MB raises it)")
            headers[key] = info
        out = {}
        for key, info in headers.items():
            try:
                with zf.open(info) as fp:
                    out[key] = np.lib.format.read_array(fp, allow_pickle=False)
            except Exception as e:
                ctx.fail(f"arrays.{key}", f"cannot read member '{info.filename}' of '{name}' ({_first_line(e)})")
    return out


def npz_array(ctx, key, a):
    """A member converted to its field's kind: reals finite, indices integral, flags 0/1."""
    place = f"arrays.{key}"
    want = NPZ_KINDS[key]
    if want == "f":
        a = a.astype(np.float64)
        bad = ~np.isfinite(a.reshape(len(a), -1)).all(axis=1) if a.size else np.zeros(0, bool)
        if bad.any():
            ctx.fail(f"{place}[{int(np.flatnonzero(bad)[0])}]", "must be finite")
        return a
    if want == "i":
        if a.dtype.kind == "f":
            whole = np.isfinite(a) & (a == np.round(a))
            if not whole.all():
                first = int(np.flatnonzero(~whole.reshape(len(a), -1).all(axis=1))[0])
                ctx.fail(f"{place}[{first}]", "expected whole numbers (indices), got a fraction")
            if a.size and np.abs(a).max() > 2 ** 53:
                ctx.fail(place, "index out of range")
        return a.astype(np.int64)
    if a.dtype.kind != "b":
        bad = (a != 0) & (a != 1)
        if bad.any():
            first = int(np.flatnonzero(bad.reshape(len(a), -1).any(axis=1))[0])
            ctx.fail(f"{place}[{first}]", "expected booleans (true/false or 0/1)")
    return a.astype(bool)


def _first_line(e):
    text = str(e).strip()
    return text.splitlines()[0][:120] if text else type(e).__name__


# -- values derived from the scene that must stay finite --------------------------------------------
def check_positions(ctx, pos, n0):
    far = np.flatnonzero(~(np.abs(pos) <= MAX_COORDINATE).all(axis=1))
    if len(far):
        i = int(far[0])
        place = f"particles[{i - n0}].pos" if i >= n0 else f"arrays.particle_pos[{i}]"
        ctx.fail(place, f"must lie within {MAX_COORDINATE:.0e} m of the origin (f64 cannot resolve "
                 "a structure's displacements farther out)")


def check_rods(ctx, rod_ids, nodes, pos, geo, r0, ids):
    """Every rod needs a direction at the start: two ends at one point (even with an explicit
    rest_length) give 0/0."""
    for j in np.flatnonzero(~(geo > 0)):
        place = f"rods[{j - r0}]" if j >= r0 else f"arrays.rod_nodes[{j}]"
        a, b = (ids[k] for k in nodes[j])
        ctx.fail(f"{place}.nodes", f"rod '{rod_ids[j]}' joins '{a}' and '{b}', which lie at the "
                 f"same point {tuple(float(c) for c in pos[nodes[j, 0]])}: it has no direction")


def check_finite_totals(ctx, values):
    """values: [(place, what, array)]; the first non-finite entry is named."""
    for place, what, arr in values:
        arr = np.asarray(arr, dtype=float)
        bad = np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1)) if arr.size else []
        if len(bad):
            ctx.fail(place(int(bad[0])), f"{what} overflows (not a finite number); the scene's values "
                     "are too large")


# -- the run-length guard --------------------------------------------------------------------------
def run_steps(dt, duration):
    """ceil(duration / dt) as a float (inf when it overflows)."""
    with np.errstate(over="ignore", divide="ignore"):
        q = np.float64(duration) / np.float64(dt)
    return math.ceil(q * (1 - 1e-12)) if math.isfinite(q) else math.inf


def check_run_length(fail, dt, duration, max_steps=None):
    """Refuse a run of more steps than the bound (docs/user-guide.md) before it starts."""
    bound = MAX_STEPS if max_steps is None else max_steps
    if not (math.isfinite(dt) and dt > 0):
        fail("simulation.dt", f"the time step must be a positive finite number, got {dt!r}")
    steps = run_steps(dt, duration)
    if steps > bound:
        shown = f"{steps:,}" if steps < 1e15 else f"{steps:.3g}" if steps < 1e300 else "more than 1e300"
        fail("simulation", f"dt = {dt:.3g} s and duration = {duration:.6g} s take {shown} steps, more "
             f"than the {bound:,} allowed; give a larger dt or a shorter duration, or raise the "
             "bound with --max-steps N")
    return steps


def decode_text(ctx, data, expected):
    """The bytes of an input file as text: one line through `ctx.fail` for binary data or text
    that is not UTF-8 (`expected`: what the file should hold, for the message)."""
    if b"\0" in data:
        ctx.fail("", f"not a text file (binary data); expected {expected}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        ctx.fail("", f"not UTF-8 text; expected {expected}")
