"""`fpm run`: a headless simulation; writes the result JSON (docs/files.md) and the history CSV."""
import argparse
import os
import sys

from engine.model.scene import INTEGRATORS
from tools.cli_helpers import InputError, add_max_steps, load, progress_printer


def add_parser(sub):
    r = sub.add_parser("run", help="headless simulation; writes the result JSON",
                       epilog="example: fpm run scenes/two_bar.yaml -o result.json --history h.csv",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="result file (default: stdout)")
    r.add_argument("--history", help="write the scene's history probes as CSV")
    r.add_argument("--dt", type=float, help="time step [s] (default: the scene's, usually auto)")
    r.add_argument("--integrator", choices=INTEGRATORS)
    r.add_argument("--precision", choices=("f64", "f32"))
    r.add_argument("--duration", type=float, help="simulated time [s]")
    r.add_argument("--brief", action="store_true", help="leave the per-particle and per-rod maps out")
    r.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "vulkan", "gpu"))
    r.add_argument("--layout", default="auto", choices=("auto", "fused", "atomic", "gather"),
                   help="kernel layout (auto: fused many-steps kernel for small scenes)")
    add_max_steps(r)
    r.set_defaults(func=cmd_run)


def cmd_run(args) -> int:
    scene = load(args.scene)
    from engine.model.model import build_model
    from engine.run.runner import settings_for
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
    from engine.run.result import build_result, dumps, write_atomic
    from engine.run.runner import make_simulation, run
    sim = make_simulation(model, st)
    outcome = run(sim, st, probes=scene.probes if args.history else (),
                  history_every=scene.history_every,
                  progress=progress_printer(f"fpm run {os.path.basename(args.scene)}"))
    for w in outcome.warnings:             # found while running (dt lowered, not at rest yet)
        print(f"fpm: warning: {w}", file=sys.stderr)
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
