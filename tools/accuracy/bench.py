"""The time of the whole built-in `fpm accuracy` study, as a user runs it: a fresh process each
time (start-up, kernel compilation and all), its wall and CPU time (user + sys of the process
and its workers) and the machine's load meanwhile.

Twice, with a Taichi offline kernel cache of its own that starts empty: `first run` compiles
every kernel (what a new user waits for, or anyone after the shared cache was cleaned), `second
run` loads them from that cache (what the user waits for from then on). A private cache keeps
the numbers independent of whatever else has filled or cleaned the user's own cache.

    python -m tools.accuracy.bench [--quick]      (also a row of `fpm bench`)
"""
from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _once(cmd, env):
    load0 = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1200, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    engines = [line for line in p.stderr.splitlines() if "engines built" in line]
    return {"ok": p.returncode == 0, "wall_s": wall, "cpu_s": cpu, "load_before": load0,
            "load_after": os.getloadavg()[0], "summary": engines[-1] if engines else "",
            "recommendations": p.stdout.strip().splitlines(), "error": p.stderr.strip()[-300:]}


def bench_row(log, quick=False):
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "tools.cli", "accuracy", "-o", os.path.join(tmp, "out")]
        cmd += ["--quick"] if quick else []
        env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=os.path.join(tmp, "ticache"))
        runs = {}
        for name in ("first run", "second run"):
            runs[name] = r = _once(cmd, env)
            log(f"accuracy: fpm accuracy{' --quick' if quick else ''}, {name}: {r['wall_s']:.1f} s wall, "
                f"{r['cpu_s']:.1f} s CPU on {os.cpu_count()} cores (load {r['load_before']:.1f} → "
                f"{r['load_after']:.1f})" + ("" if r["ok"] else f"; FAILED: {r['error']}"))
    return {"command": "fpm accuracy" + (" --quick" if quick else ""), "cores": os.cpu_count(),
            "ok": all(r["ok"] for r in runs.values()), "runs": runs}


def bench_markdown(row):
    out = [f"`{row['command']}`, the whole study in a fresh process ({row['cores']} cores; CPU = user + "
           "sys of the process and its workers; first run: an empty kernel cache, everything compiled; "
           "second run: the kernels loaded from that cache):", "",
           "| run | wall [s] | CPU [s] | load average before → after |", "|---|---:|---:|---|"]
    for name, r in row["runs"].items():
        out.append(f"| {name}{'' if r['ok'] else ' (FAILED)'} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                   f"{r['load_before']:.1f} → {r['load_after']:.1f} |")
    return out


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(prog="python -m tools.accuracy.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the study's --quick ladder")
    args = ap.parse_args(argv)
    row = bench_row(lambda s: print(s, file=sys.stderr, flush=True), args.quick)
    print("\n".join(bench_markdown(row)))
    return 0 if row["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
