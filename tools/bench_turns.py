"""Speed compared in turn, block by block, each side in a process of its own: `fpm bench --against
CHECKOUT` (this engine against another checkout's) and the interleaved C column of the end-to-end
table (this engine against tools/c_step.c).

Why: on a shared machine the speed drifts by tens of percent over seconds, so two runs of a
benchmark taken one after the other do not resolve 5%. Here each side is a worker process that
builds and compiles its simulations once and then times one block of steps at a time when asked.
The master asks the sides in turn, A B B A A B …, with a pause between blocks (the C side's OpenMP
workers spin for a moment after a block; the pause keeps that spin out of the next block). A slow
spell then falls on neighbouring blocks of both sides alike. Each row reports the median of its
per-round ratios, with their quartiles, and each side's median rate.

Workers (`python tools/bench_turns.py --worker KIND ARG`, one JSON object per line each way):
  engine ROOT  the engine of the checkout at ROOT, through the API that checkouts since 7f015dc
               share (lattice_model, engine.run.runner.settings_for / make_simulation,
               engine.model.scene.load_scene, engine.model.model.build_model, Simulation.advance)
  c LIBRARY    the plain C reference built as a shared library, on a file from
               tools.bench.write_c_input
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAUSE_S = 0.005           # between two blocks (a 20 ms pause let the cores go idle, and the
                          # engine's team launch (engine/core/team.py) after it ran at 2/3 of
                          # its speed: 114 against 170 M rod-updates/s at 1,008 rods, measured)
C_SPINCOUNT = "20000"     # libgomp's spin before an idle worker sleeps (default 300,000, ~6 ms
                          # here): spins past the end of a C block, not into the next one
BLOCK_S = 0.12            # the length of a block [s], from a probe of side B (this engine)

# the rows `fpm bench --against` times: lattices ({"lattice": [nx, ny], "integrator": …}, the
# end-to-end table's material: long runs stay elastic-plastic, no mechanism) and shipped scenes
# ({"scene": path}, their own integrator and dt); a row may also give "dt"
LATTICE = {"load": 0.1, "fy": 2.0e5, "damping": 2.0e3}
AGAINST_ROWS = [{"lattice": [18, 18], "integrator": "verlet"},
                {"lattice": [100, 100], "integrator": "verlet"},
                {"lattice": [577, 577], "integrator": "verlet"},
                {"lattice": [577, 577], "integrator": "taylor2"},
                {"lattice": [577, 577], "integrator": "euler"},
                {"scene": "scenes/disc_box.yaml"},
                {"scene": "scenes/newtons_cradle.yaml"}]
AGAINST_QUICK = [AGAINST_ROWS[0], AGAINST_ROWS[1], AGAINST_ROWS[5]]


class Worker:
    """One side: a worker process and its line protocol."""

    def __init__(self, kind, arg, env=None):
        self.kind = kind
        self.p = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", kind, arg],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                  env=dict(os.environ, **(env or {})), cwd=ROOT)

    def ask(self, **req):
        self.p.stdin.write(json.dumps(req) + "\n")
        self.p.stdin.flush()
        line = self.p.stdout.readline()
        if not line:
            raise RuntimeError(f"bench worker ({self.kind}) ended: exit {self.p.wait()}")
        reply = json.loads(line)
        if "error" in reply:
            raise RuntimeError(f"bench worker ({self.kind}): {reply['error']}")
        return reply

    def close(self):
        try:
            self.ask(cmd="quit")
        except (RuntimeError, BrokenPipeError, ValueError):
            pass
        self.p.wait(timeout=60)


def in_turn(a, b, row, rounds, block_s=BLOCK_S):
    """Build `row` on both workers, then `rounds` rounds of one block on each side, in turn (A B,
    then B A, …; B is this checkout's engine: the row's label, count and block length are its).
    Returns
    {per_step_a, per_step_b: medians [s], ratio: median of t_a/t_b (B's speed over A's),
    quartiles, steps}."""
    ra, rb = a.ask(cmd="build", row=row), b.ask(cmd="build", row=row)
    steps = max(1, int(block_s / max(rb["probe_s"], 1e-9)))
    ta, tb = [], []
    for k in range(rounds):
        for w, out in ((a, ta), (b, tb))[::1 - 2 * (k % 2)]:     # A B, then B A: no side always first
            out.append(w.ask(cmd="time", steps=steps)["s"] / steps)
            time.sleep(PAUSE_S)
    ratios = [x / y for x, y in zip(ta, tb)]
    q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else [ratios[0]] * 3
    return {"label": rb["label"], "layout_a": ra["layout"], "layout_b": rb["layout"],
            "count": rb["count"], "per": rb["per"], "steps": steps, "rounds": rounds,
            "per_step_a": statistics.median(ta), "per_step_b": statistics.median(tb),
            "ratio": statistics.median(ratios), "ratio_quartiles": [q[0], q[2]],
            "ratio_of_sums": sum(ta) / sum(tb)}


def against(other, rows, rounds, log):
    """This checkout's engine (B) against the one at `other` (A), row by row."""
    a, b = Worker("engine", os.path.abspath(other)), Worker("engine", ROOT)
    out = []
    try:
        for row in rows:
            r = in_turn(a, b, row, rounds)
            out.append(r)
            log(f"against: {r['label']:42s} {r['layout_b']:7s} this / other {r['ratio']:.3f} "
                f"[{r['ratio_quartiles'][0]:.3f}–{r['ratio_quartiles'][1]:.3f}]  "
                f"({r['count'] / r['per_step_b'] / 1e6:.1f} against {r['count'] / r['per_step_a'] / 1e6:.1f} M {r['per']}/s)")
    finally:
        a.close()
        b.close()
    return out


def against_c(lib, data, row, rounds, threads):
    """This engine (B) against the plain C library (A) on the lattice of `row` (`data` holds it
    for C, `row["dt"]` is both sides' step)."""
    a = Worker("c", lib, env={"OMP_NUM_THREADS": str(threads), "FPM_C_DATA": data,
                              "GOMP_SPINCOUNT": C_SPINCOUNT})
    b = Worker("engine", ROOT)
    try:
        return in_turn(a, b, row, rounds)
    finally:
        a.close()
        b.close()


def markdown_against(rows, other):
    out = ["", f"This checkout against `{other}`, each engine in a worker process of its own, blocks "
           f"of ~{BLOCK_S:.2f} s taken in turn ({rows[0]['rounds'] if rows else 0} rounds a row); "
           "this / other: the median of the per-round speed ratios, quartiles in brackets:", "",
           "| row | layout (this) | this M/s | other M/s | this / other |", "|---|---|---:|---:|---:|"]
    out += [f"| {r['label']} | {r['layout_b']} | {r['count'] / r['per_step_b'] / 1e6:.2f} | "
            f"{r['count'] / r['per_step_a'] / 1e6:.2f} | {r['ratio']:.3f} "
            f"[{r['ratio_quartiles'][0]:.3f}–{r['ratio_quartiles'][1]:.3f}] |" for r in rows]
    return out


# -- the workers --------------------------------------------------------------------------------
def _serve(build, reply):
    sim = None
    for line in sys.stdin:
        req = json.loads(line)
        try:
            if req["cmd"] == "quit":
                break
            if req["cmd"] == "build":
                sim = None
                sim, info = build(req["row"])
                reply(info)
            elif req["cmd"] == "time":
                reply({"s": sim(int(req["steps"]))})
        except Exception as e:      # the master reports it and stops
            reply({"error": f"{type(e).__name__}: {e}"})


def probe(timed, least_s=0.02):
    """Seconds per step of `timed(steps)`, from blocks doubled until one lasts `least_s`: a
    one-step probe of a lecture-size lattice is mostly the launch (0.10 ms for a 10 µs step), so
    the blocks sized from it lasted ~12 ms instead of BLOCK_S, and a core waking from the pause
    between blocks ran a third of each block slow (both sides of a 1,008-rod row, engine against
    itself, read 62–67 M rod-updates/s in turn and 97 alone)."""
    steps = 1
    while True:
        s = timed(steps)
        if s >= least_s or steps >= 1 << 20:
            return s / steps
        steps *= 2


def _lattice_writer():
    """The target checkout's lattice writer, looked up by name at run time (in a worker the
    `tools` package is the target checkout's, not necessarily this one): tools.bench_common in
    newer checkouts, tools.bench in older ones."""
    import importlib
    for name in ("tools.bench_common", "tools.bench"):
        try:
            return importlib.import_module(name).lattice_model
        except (ImportError, AttributeError):
            pass
    raise RuntimeError("no lattice_model in this checkout's tools")


def _engine_name(path, name):
    """engine.<layer>.<module>.<name> of the target checkout, or engine.<module>.<name> in one from
    before engine/ had layer packages (the code `--against` compares with)."""
    import importlib
    for mod in ("engine." + path, "engine." + path.rpartition(".")[2]):
        try:
            return getattr(importlib.import_module(mod), name)
        except ImportError:
            pass
    raise RuntimeError(f"no {name} in this checkout's engine")


def engine_worker(root, reply):
    sys.path[0] = root               # the other checkout's packages, not this script's folder
    import engine
    if not os.path.abspath(engine.__file__).startswith(os.path.join(os.path.abspath(root), "")):
        # (an editable install puts this checkout on the path too: never time it in root's place)
        reply({"error": f"no engine in {root} (found {os.path.dirname(engine.__file__)})"})
        return
    from tools.backend import init
    init("cpu")
    import taichi as ti
    build_model = _engine_name("model.model", "build_model")
    make_simulation = _engine_name("run.runner", "make_simulation")
    settings_for = _engine_name("run.runner", "settings_for")
    load_scene = _engine_name("model.scene", "load_scene")
    lattice_model = _lattice_writer()
    tmp = tempfile.mkdtemp()

    def build(row):
        if "lattice" in row:
            nx, ny = row["lattice"]
            scene, model, _ = lattice_model(nx, ny, tmp, **LATTICE)
            label, count, per = f"lattice {model.n_rods:,} rods {row['integrator']}", model.n_rods, "rod-updates"
        else:
            scene = load_scene(os.path.join(ROOT, row["scene"]))
            model = build_model(scene)
            label, count, per = os.path.basename(row["scene"]), model.n_particles, "particle-steps"
        st = settings_for(scene, model, dt=row.get("dt"), integrator=row.get("integrator"))
        sim = make_simulation(model, st)
        sim.advance(2)
        ti.sync()

        def timed(steps):
            ti.sync()
            t0 = time.perf_counter()
            sim.advance(steps)
            ti.sync()
            return time.perf_counter() - t0
        return timed, {"label": label, "layout": sim.layout, "count": count, "per": per, "probe_s": probe(timed)}
    _serve(build, reply)


def c_worker(lib_path, reply):
    import ctypes
    lib = ctypes.CDLL(lib_path)
    lib.c_step_run.restype = ctypes.c_double
    lib.c_step_run.argtypes = [ctypes.c_long, ctypes.c_int, ctypes.c_double]
    lib.c_step_integrator.argtypes = [ctypes.c_char_p]
    loaded = []

    def build(row):
        if not loaded:
            if lib.c_step_load(os.environ["FPM_C_DATA"].encode()) != 0:
                raise RuntimeError("c_step_load failed")
            loaded.append(1)
        integ, dt = lib.c_step_integrator(row["integrator"].encode()), float(row["dt"])
        lib.c_step_run(2, integ, dt)

        def timed(steps):
            return lib.c_step_run(steps, integ, dt) * steps
        return timed, {"label": f"C {row['integrator']}", "layout": "c", "count": 0, "per": "rod-updates",
                       "probe_s": probe(timed)}
    _serve(build, reply)


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "--worker":
    out = os.fdopen(os.dup(1), "w")   # replies on the original stdout; prints of the engine go to stderr
    os.dup2(2, 1)

    def reply(obj):
        out.write(json.dumps(obj) + "\n")
        out.flush()
    (engine_worker if sys.argv[2] == "engine" else c_worker)(sys.argv[3], reply)
