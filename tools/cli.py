"""The `fpm` command (SPEC §3). Each subcommand is a function `cmd_X(args) -> int`; `main(argv)`
is callable from tests. Exit codes: 0 ok, 2 bad input, 3 diverged, 1 anything else."""
from __future__ import annotations

import argparse
import os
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
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w < 64 or h < 64 or w > 8192 or h > 8192:
            raise ValueError
        return w, h
    except ValueError:
        raise InputError(f"--size: expected WIDTHxHEIGHT between 64 and 8192, e.g. 800x500, got '{text}'")


def load(path):
    from engine.scene import load_scene
    return load_scene(path)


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
                      precision=args.precision, duration=args.duration, layout=args.layout)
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
    p = argparse.ArgumentParser(prog="fpm", description="FPM Studio: the finite particle method "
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
    r.set_defaults(func=cmd_run)

    from tools import commands
    commands.add_parsers(sub)
    return p


def main(argv=None) -> int:
    quiet_taichi()
    parser = build_parser()
    args = parser.parse_args(argv)
    from engine.scene import SceneError
    try:
        return args.func(args)
    except (SceneError, InputError) as e:
        print(f"fpm: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fpm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except Exception as e:  # one line, never a traceback (FPM_DEBUG=1 shows it)
        if os.environ.get("FPM_DEBUG"):
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"fpm: error: {type(e).__name__}: {msg}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
