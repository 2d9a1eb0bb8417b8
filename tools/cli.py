"""The `fpm` command (SPEC §3). Each subcommand is a function `cmd_X(args) -> int`; `main(argv)`
is callable from tests. Exit codes: 0 ok, 2 bad input, 3 diverged, 1 anything else."""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys

from tools.backend import quiet_taichi

EXAMPLES = """examples:
  fpm run scenes/two_bar.yaml -o result.json
  fpm run scenes/hyperstatic_square.yaml --history h.csv --integrator verlet
  fpm render scenes/hyperstatic_lesson.yaml -o lesson.gif --frames-dir frames/
  fpm view scenes/pratt_bridge.yaml
  fpm force-method scenes/hyperstatic_square.yaml --redundant rod:CD --png stages.png
  fpm check scenes/pratt_bridge.yaml -o check.json --png modes.png
  fpm influence scenes/pratt_bridge.yaml --rod U1L2 --path L0,L1,L2,L3,L4 --png inf.png
  fpm accuracy -o out/accuracy
  fpm bench -o out/bench
"""


class InputError(Exception):
    """Bad command-line input: one line, exit 2."""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every `finally` cleans up (exit 143)."""


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block), exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def whole_number(text):
    """An integer option in any YAML 1.2 form: 1000, 1e3, 1.0e3."""
    try:
        v = float(text)
        if math.isfinite(v) and v == int(v):
            return int(v)
    except (ValueError, OverflowError):
        pass
    raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'")


# Every command-line number, whatever the command, goes through these rules (SPEC §2–§3):
# name → (option, integer?, lowest, highest).
NUMBER_RULES = {
    "dt": ("--dt", False, 0.0, math.inf),                 # > 0; tiny steps meet the run-length guard
    "duration": ("--duration", False, 0.0, math.inf),     # > 0
    "scale": ("--scale", False, 1e-12, 1e12),
    "fps": ("--fps", True, 1, 100),
    "frames": ("--frames", True, 2, 2000),
    "max_steps": ("--max-steps", True, 1, 10 ** 18),
    "exit_after": ("--exit-after", False, 0.0, 1e6),
}
# commands whose -o is a folder they create
FOLDER_OUTPUT = {"lesson", "accuracy", "bench"}


def validate_args(args):
    """Check every number and output path of the parsed command line before any work starts."""
    for name, (opt, integer, lo, hi) in NUMBER_RULES.items():
        v = getattr(args, name, None)
        if v is None or isinstance(v, bool):
            continue
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{opt}: must be a finite number, got {v}")
        if integer and v != int(v):
            raise InputError(f"{opt}: expected a whole number, got {v}")
        if lo == 0.0 and not v > 0:
            raise InputError(f"{opt}: must be positive, got {v:g}")
        if not lo <= v <= hi:
            raise InputError(f"{opt}: must be between {lo:g} and {hi:g}, got {v:g}")
    if isinstance(getattr(args, "size", None), str):
        parse_size(args.size)
    cmd = getattr(args, "command", "")
    scene = getattr(args, "scene", None)
    seen = {os.path.realpath(scene): "the scene file"} if isinstance(scene, str) and scene else {}
    for name, opt in (("output", "-o"), ("history", "--history"), ("png", "--png"),
                      ("screenshot", "--screenshot"), ("log", "--log"), ("frames_dir", "--frames-dir")):
        path = getattr(args, name, None)
        if isinstance(path, str):
            folder = name == "frames_dir" or (name == "output" and cmd in FOLDER_OUTPUT)
            check_output_path(opt, path, folder=folder, create_parents=cmd in FOLDER_OUTPUT)
            real = os.path.realpath(path)
            if real in seen:      # `-o scene.yaml` overwrote the student's scene with the result
                raise InputError(f"{opt} {path}: is {seen[real]}; give another file name")
            seen[real] = f"also given to {opt}"


def check_output_path(opt, path, folder=False, create_parents=False):
    """An output path the command can write, or InputError naming the user's path (SPEC §3:
    checked before any work starts)."""
    if not path:
        raise InputError(f"{opt}: empty path")
    full = os.path.abspath(path)
    if folder:
        if os.path.exists(full) and not os.path.isdir(full):
            raise InputError(f"{opt} {path}: exists and is not a folder")
        if os.path.isdir(full):
            if not os.access(full, os.W_OK):
                raise InputError(f"{opt} {path}: the folder is not writable")
            return
    elif os.path.isdir(full):
        raise InputError(f"{opt} {path}: is a folder; give a file name")
    parent = os.path.dirname(full)
    if create_parents:
        while parent and not os.path.exists(parent):
            parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        shown = os.path.dirname(path.rstrip("/")) or "."
        probe = parent
        while probe and not os.path.exists(probe):
            probe = os.path.dirname(probe)
        if probe and not os.path.isdir(probe):        # a file where a folder is needed
            raise InputError(f"{opt} {path}: '{os.path.relpath(probe)}' is a file, not a folder")
        raise InputError(f"{opt} {path}: the folder '{shown}' does not exist")
    if not os.access(parent, os.W_OK):
        shown = os.path.dirname(path.rstrip("/")) or "."
        raise InputError(f"{opt} {path}: the folder '{shown}' is not writable")


def write_json(path, doc):
    """A command's JSON document: atomically to `path`, or on stdout when no path is given."""
    from engine.result import write_atomic
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
    if path:
        write_atomic(path, text)
    else:
        sys.stdout.write(text)


def progress_printer(label, stream=None):
    """A one-line progress bar on a terminal; nothing when the output is piped."""
    stream = stream or sys.stderr     # looked up now: a default bound at import outlives a closed stream
    if not stream.isatty():
        return None

    def show(frac, t):
        n = int(frac * 30)
        stream.write(f"\r{label} [{'#' * n}{'.' * (30 - n)}] {frac * 100:5.1f}%  t = {t:.4g} s")
        if frac >= 1.0:
            stream.write("\n")
        stream.flush()
    return show


def parse_size(text):
    from engine.limits import SIZE_RANGE, parse_size_text
    wh = parse_size_text(text)
    lo, hi = SIZE_RANGE
    if wh is None or not all(lo <= c <= hi for c in wh):
        raise InputError(f"--size: expected WIDTHxHEIGHT between {lo} and {hi}, e.g. 800x500, got '{text}'")
    return wh


def load(path):
    from engine.scene import load_scene
    try:
        size = os.path.getsize(path)
    except OSError:
        size = 0
    from engine.limits import MAX_SCENE_BYTES, limit_from_env
    if 1 << 20 < size <= limit_from_env("FPM_MAX_SCENE_MB", MAX_SCENE_BYTES):     # seconds of parsing
        print(f"fpm: reading {os.path.basename(path)} ({size / (1 << 20):.1f} MB)…", file=sys.stderr)
    scene = load_scene(path)
    if not len(scene.particle_ids):     # nothing to run, check or draw (render and check --png crashed)
        from engine.scene import SceneError
        raise SceneError(f"{path}: particles: the scene has no particles (list at least one, or give arrays:)")
    return scene


def interruptible(fn, *args, **kwargs):
    """fn(*args) in a worker thread, the main thread waiting in short slices: Ctrl-C acts within
    0.1 s even while NumPy/LAPACK holds the worker for many seconds (a dense solve)."""
    import threading
    box = {}

    def work():
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as e:      # handed back to the caller below
            box["error"] = e
    t = threading.Thread(target=work, daemon=True)
    t.start()
    while t.is_alive():
        t.join(0.1)
    if "error" in box:
        raise box["error"]
    return box["value"]


def add_max_steps(parser):
    from engine.limits import MAX_STEPS
    parser.add_argument("--max-steps", type=whole_number, default=None, metavar="N",
                        help=f"refuse a run of more steps than N (default {MAX_STEPS:.0e})")


def cmd_run(args) -> int:
    scene = load(args.scene)
    from engine.model import build_model
    from engine.runner import settings_for
    if args.dt is not None and not args.dt > 0:
        raise InputError(f"--dt: must be a positive number of seconds, got {args.dt}")
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration: must be positive, got {args.duration}")
    if args.layout == "fused" and args.arch != "cpu":
        raise InputError(f"--layout fused: not on --arch {args.arch} (its serial loops do not run correctly "
                         "on Taichi's Vulkan backend); use auto, gather or atomic")
    model = build_model(scene)
    st = settings_for(scene, model, dt=args.dt, integrator=args.integrator,
                      precision=args.precision, duration=args.duration, layout=args.layout,
                      max_steps=args.max_steps)
    for w in st.warnings:
        print(f"fpm: warning: {w}", file=sys.stderr)
    from tools.backend import init
    init(args.arch)
    from engine.result import build_result, dumps, write_atomic
    from engine.runner import make_simulation, run
    sim = make_simulation(model, st)
    outcome = run(sim, st, probes=scene.probes if args.history else (),
                  history_every=scene.history_every,
                  progress=progress_printer(f"fpm run {os.path.basename(args.scene)}"))
    res = build_result(model, st, outcome, scene.name, brief=args.brief)
    text = dumps(res)
    if args.history:
        import csv
        import io
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(outcome.history_header)
        w.writerows([[repr(float(v)) for v in row] for row in outcome.history])
        write_atomic(args.history, buf.getvalue())
    if args.output:
        write_atomic(args.output, text + "\n")
    else:
        sys.stdout.write(text + "\n")
    if outcome.status == "diverged":
        print(f"fpm: diverged: {outcome.message}", file=sys.stderr)
        return 3
    return 0


def build_parser():
    p = OneLineParser(prog="fpm", description="FPM Studio: the finite particle method "
                                "for teaching structural mechanics.", epilog=EXAMPLES,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    r = sub.add_parser("run", help="headless simulation; writes the result JSON",
                       epilog="example: fpm run scenes/two_bar.yaml -o result.json --history h.csv",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="result file (default: stdout)")
    r.add_argument("--history", help="write the scene's history probes as CSV")
    r.add_argument("--dt", type=float, help="time step [s] (default: the scene's, usually auto)")
    r.add_argument("--integrator", choices=("taylor2", "verlet", "euler"))
    r.add_argument("--precision", choices=("f64", "f32"))
    r.add_argument("--duration", type=float, help="simulated time [s]")
    r.add_argument("--brief", action="store_true", help="leave the per-particle and per-rod maps out")
    r.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "vulkan", "gpu"))
    r.add_argument("--layout", default="auto", choices=("auto", "fused", "atomic", "gather"),
                   help="kernel layout (auto: fused many-steps kernel for small scenes)")
    add_max_steps(r)
    r.set_defaults(func=cmd_run)

    from tools import commands
    commands.add_parsers(sub)
    return p


def main(argv=None) -> int:
    quiet_taichi()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:         # a usage error (one line, exit 2) or --help (exit 0)
        return e.code if isinstance(e.code, int) else 2
    from engine.result import remove_temps
    from engine.scene import SceneError
    old_term = _catch_sigterm()
    try:
        validate_args(args)
        return args.func(args)
    except (SceneError, InputError) as e:
        print(f"fpm: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return _stop(130, "interrupted", argv)
    except Terminated:
        return _stop(143, "terminated", argv)
    except BrokenPipeError:
        return 1
    except Exception as e:  # one line, never a traceback (FPM_DEBUG=1 shows it)
        if os.environ.get("FPM_DEBUG"):
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"fpm: error: {type(e).__name__}: {msg}", file=sys.stderr)
        return 1
    finally:
        remove_temps()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _stop(code, what, argv):
    """After Ctrl-C or SIGTERM: temp files removed, one line; from the console, leave at once
    (interpreter and Taichi teardown, or a worker still in LAPACK, would take seconds)."""
    from engine.result import remove_temps
    remove_temps()
    print(f"fpm: {what}", file=sys.stderr)
    if argv is None:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _catch_sigterm():
    """SIGTERM raises Terminated in the main thread (temp files are removed on the way out)."""
    def on_term(signum, frame):
        raise Terminated()
    try:
        return signal.signal(signal.SIGTERM, on_term)
    except ValueError:          # not the main thread (a test harness): leave it alone
        return None


if __name__ == "__main__":
    sys.exit(main())
