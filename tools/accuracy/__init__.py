"""`fpm accuracy [SCENE --quantity Q]`: what accuracy costs in time.

For each integrator (taylor2, verlet, euler) × precision (f64, f32) and a ladder of dt from the
stable limit (engine/run/stability.py) down, the error of a quantity against its reference and the
wall time of the run. Without SCENE, the built-in problems (tools/accuracy/problems.py), all
with exact references: a rod–mass oscillator (closed form), the two-bar truss and the
hyperstatic square in the linear range (direct stiffness), an elastic and a yielding rod loaded
past yield and unloaded (closed-form plastic strain). With SCENE, the quantity Q of that scene
(tools/accuracy/scene.py). Ends with a recommendation: the cheapest setting whose error is at
most --target. Writes accuracy.csv, accuracy.md and accuracy.png into the output folder.

Timing (tools/accuracy/sweep.py): one engine per integrator × precision, compiled and warmed up
before any timing; the minimum of repeated runs. The configurations are shared among worker
processes (two by default), each timing its own runs.
"""
from __future__ import annotations

import math
import os
import sys
import time

from tools.accuracy.sweep import INTEGRATORS, PRECISIONS

QUICK = {"oscillator": (0.9, 0.1, 0.003, 0.001, 0.0003), "two_bar": (0.9, 0.1), "square": (0.9, 0.1),
         "plastic": (0.9, 0.1)}


def add_parser(sub):
    import argparse
    r = sub.add_parser("accuracy", help="what accuracy costs in time: table + chart",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples: fpm accuracy -o out/accuracy\n"
                              "  fpm accuracy scenes/hyperstatic_square.yaml --quantity rod:CD.force\n"
                              "  fpm accuracy scenes/two_bar.yaml --quantity node:C.displacement --target 1e-4")
    r.add_argument("scene", nargs="?", help="a scene file (default: the built-in study)")
    r.add_argument("--quantity",
                   help="rod:ID.force|strain|plastic_strain|length, node:ID.displacement|position|velocity|"
                        "reaction, or state (every displacement; the default)")
    r.add_argument("--target", type=float, default=1e-3, help="relative error to meet (default 1e-3)")
    r.add_argument("-o", "--output", help="output folder, made if missing (default: out/accuracy)")
    r.add_argument("--quick", action="store_true", help="fewer dt values")
    r.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes timing configurations side by side (default: 2, or 1 on one core)")
    r.set_defaults(func=cmd_accuracy)


# -- the problems, built the same way in every worker --------------------------------------------
def build_problems(spec):
    if spec[0] == "builtin":
        from tools.accuracy.problems import BUILTIN
        return [BUILTIN[k]() for k in spec[1]]
    _, path, quantity, target, fracs = spec
    from tools.accuracy.scene import scene_problem
    return [scene_problem(path, quantity, target, fracs)]


def _with_fracs(problems, spec, quick):
    """The built-in problems' shorter ladders for --quick (a scene's come with its spec)."""
    if spec[0] == "builtin" and quick:
        for p in problems:
            p.fracs = QUICK.get(p.key, p.fracs)
    return problems


def _line(row, stream=None):
    stream = stream or sys.stderr
    err = row["error"]
    e = "diverged" if row["status"] == "diverged" else (f"error {err:.2g}" if math.isfinite(err) else "")
    stream.write(f"fpm accuracy: {row['problem']} {row['integrator']} {row['precision']} "
                 f"dt = {row['dt']:.3g} s ({row['dt_fraction']:g} × limit): {row['steps']} steps, "
                 f"{row['wall_s'] * 1e3:.3g} ms ({row['step_s'] * 1e9:.3g} ns/step) {e}\n")
    stream.flush()


def _job(job):
    """One integrator × precision over every problem: (rows, reference values, engines built)."""
    spec, integ, prec, quick = job
    from tools.backend import init
    init("cpu")
    from tools.accuracy.sweep import Engines, sweep
    problems = _with_fracs(build_problems(spec), spec, quick)
    engines = Engines(problems)
    rows, refs = sweep(problems, (integ,), (prec,), engines=engines, on_row=_line, reference_runs=True)
    built = len(engines.sims)
    engines.drop()
    return rows, refs, built


CONFIGS = tuple((i, p) for p in PRECISIONS for i in ("verlet", "euler", "taylor2"))  # verlet f64 first: it
# also runs the fine-dt reference


def _import_chart():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401


def study(spec, quick=False, workers=2, configs=CONFIGS):
    """All rows of the study (errors filled in), the problems, the time it took [s] and the
    number of engines (Simulation instances) built."""
    t0 = time.perf_counter()
    jobs = [(spec, i, p, quick) for i, p in configs]
    if workers <= 1:
        results = [_job(j) for j in jobs]
        problems = _with_fracs(build_problems(spec), spec, quick)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool
        # a worker that dies (a crash inside a kernel) breaks the pool at once instead of
        # leaving the study waiting for it
        with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=mp.get_context("spawn")) as ex:
            futures = [ex.submit(_job, j) for j in jobs]
            # while the workers compile and time: what the report needs here (the last worker
            # to finish leaves a core free, and this would wait for it anyway)
            problems = _with_fracs(build_problems(spec), spec, quick)
            _import_chart()
            results = []
            for j, fut in zip(jobs, futures):
                try:
                    results.append(fut.result())
                except BrokenProcessPool:
                    raise RuntimeError(f"a worker process died while timing {j[1]} {j[2]} (or beside it); "
                                       "rerun with --workers 1 to see where") from None
    rows, built = [], 0
    for r, refs, n in results:
        rows += r
        built += n
        for p in problems:
            if p.key in refs:
                p.reference = refs[p.key]
    from tools.accuracy.sweep import fill_errors
    fill_errors(rows, problems)
    order = {p.key: k for k, p in enumerate(problems)}
    rows.sort(key=lambda r: (order[r["problem"]], INTEGRATORS.index(r["integrator"]),
                             PRECISIONS.index(r["precision"]), -r["dt"]))
    return rows, problems, time.perf_counter() - t0, built


def cmd_accuracy(args):
    from tools.cli_helpers import InputError
    if not args.target > 0 or not args.target < 1:
        raise InputError(f"--target: a relative error between 0 and 1, e.g. 1e-3, got {args.target}")
    if args.quantity is not None and not args.scene:
        raise InputError("--quantity: name a SCENE too (the built-in study has its own quantities)")
    if args.workers < 1:
        raise InputError(f"--workers: at least 1, got {args.workers}")
    if args.output is None:
        args.output = os.path.join("out", "accuracy")
    # the output folder is made (with its parents) when the study is done; check now that it can be
    up = os.path.abspath(args.output)
    while not os.path.exists(up):
        up = os.path.dirname(up)
    if not os.path.isdir(up) or not os.access(up, os.W_OK):
        where = "is not a folder" if not os.path.isdir(up) else "is not writable"
        raise InputError(f"-o {args.output}: {up} {where}")
    if args.scene:
        from tools.accuracy.scene import QUICK_FRACS, QuantityError, scene_problem
        try:
            args.quantity = args.quantity or "state"
            scene_problem(args.scene, args.quantity, args.target)     # bad input: exit 2 before any work
        except QuantityError as e:
            raise InputError(str(e))
        spec = ("scene", args.scene, args.quantity, args.target, QUICK_FRACS if args.quick else None)
    else:
        from tools.accuracy.problems import BUILTIN
        spec = ("builtin", tuple(BUILTIN))
    rows, problems, took, built = study(spec, args.quick, args.workers)
    from tools.accuracy.report import recommendations, workers_text, write_outputs
    lines = recommendations(rows, problems, args.target)
    write_outputs(rows, problems, args.output, args.target, took, args.workers)
    print(f"fpm accuracy: {len(rows)} runs in {took:.1f} s ({workers_text(args.workers)}, "
          f"{built} engines built; compile and warm-up excluded from the times) → "
          f"{args.output}/accuracy.md, accuracy.csv, accuracy.png", file=sys.stderr)
    for p in problems:
        if not p.reference_kind.startswith(("closed", "linear")):
            print(f"fpm accuracy: {p.key}: reference is {p.reference_kind}", file=sys.stderr)
    print("\n".join(lines))
    return 0


def bench_row(log, quick=False):
    """`fpm bench`'s accuracy row (tools/accuracy/bench.py)."""
    from tools.accuracy.bench import bench_row as row
    return row(log, quick)


def bench_markdown(row):
    from tools.accuracy.bench import bench_markdown as md
    return md(row)
