"""What every `fpm` subcommand shares: the one-line input error, the checks of numbers and
output paths made before any work starts (docs/scene-format.md, docs/user-guide.md), the scene loader with its size notice,
JSON output, the progress bar. The *_cmd modules import this; it imports no command."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys


class InputError(Exception):
    """Bad command-line input: one line, exit 2."""


def whole_number(text):
    """An integer option in any YAML 1.2 form: 1000, 1e3, 1.0e3."""
    try:
        v = float(text)
        if math.isfinite(v) and v == int(v):
            return int(v)
    except (ValueError, OverflowError):
        pass
    raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'")


# Every command-line number, whatever the command, goes through these rules (docs/scene-format.md, docs/user-guide.md):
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
    if isinstance(getattr(args, "scene", None), str):     # a shipped scene by its short name
        from tools.shipped import resolve_scene
        args.scene = resolve_scene(args.scene)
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
                      ("screenshot", "--screenshot"), ("log", "--log"), ("frames_dir", "--frames-dir"),
                      ("doc", "--doc")):
        path = getattr(args, name, None)
        if isinstance(path, str):
            folder = name == "frames_dir" or (name == "output" and cmd in FOLDER_OUTPUT)
            check_output_path(opt, path, folder=folder, create_parents=cmd in FOLDER_OUTPUT)
            real = os.path.realpath(path)
            if real in seen:      # `-o scene.yaml` overwrote the student's scene with the result
                raise InputError(f"{opt} {path}: is {seen[real]}; give another file name")
            seen[real] = f"also given to {opt}"


def check_output_path(opt, path, folder=False, create_parents=False):
    """An output path the command can write, or InputError naming the user's path (docs/user-guide.md:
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
    from engine.run.result import write_atomic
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
    from engine.model.limits import SIZE_RANGE, parse_size_text
    wh = parse_size_text(text)
    lo, hi = SIZE_RANGE
    if wh is None or not all(lo <= c <= hi for c in wh):
        raise InputError(f"--size: expected WIDTHxHEIGHT between {lo} and {hi}, e.g. 800x500, got '{text}'")
    return wh


def load(path):
    from engine.model.scene import load_scene
    try:
        size = os.path.getsize(path)
    except OSError:
        size = 0
    from engine.model.limits import MAX_SCENE_BYTES, limit_from_env
    if 1 << 20 < size <= limit_from_env("FPM_MAX_SCENE_MB", MAX_SCENE_BYTES):     # seconds of parsing
        print(f"fpm: reading {os.path.basename(path)} ({size / (1 << 20):.1f} MB)…", file=sys.stderr)
    scene = load_scene(path)
    if not len(scene.particle_ids):     # nothing to run, check or draw (render and check --png crashed)
        from engine.model.scene import SceneError
        raise SceneError(f"{path}: particles: the scene has no particles (list at least one, or give arrays:)")
    return scene


def add_max_steps(parser):
    from engine.model.limits import MAX_STEPS
    parser.add_argument("--max-steps", type=whole_number, default=None, metavar="N",
                        help=f"refuse a run of more steps than N (default {MAX_STEPS:.0e})")
