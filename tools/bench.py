"""`fpm bench`: throughput of the engine against the NumPy reference, measured in the same run.

Reports, with medians of several runs:
  * lattices of ~1e3, 3e4, 1e6, 3e6 rods (plasticity, damping, loads): rod-updates/s (one rod
    force + its share of integration per rod per step), the layout that ran, the NumPy reference
    step in the same run and the ratio, bytes of field memory per rod, scene load time;
  * a 3D braced space lattice of ~1e6 rods beside the 2D one, interleaved (tools/bench3d.py);
  * disc boxes of 1e3, 1e4, 1e5 particles with collisions and walls: particle-steps/s;
  * the cost of each effect (on/off) on a lattice;
  * start-up (import + first step, warm cache) in a fresh process;
  * lecture scenes in real time: substeps per 1/60 s frame and frames per second with the
    software renderer;
  * render cost per frame for 1e2…1e5 rods at 640×480 and 1280×720, per backend, and a 100-frame GIF;
  * end to end: `fpm run --brief` rates from the difference of two runs of different length (in
    subprocesses: start-up, loading and the result cancel out, the runner's checks stay in),
    beside the in-process `Simulation.advance` rate and a plain C reference of the same step
    (tools/c_step.c, compiled here with gcc and OpenMP on 2 threads), run back to back, at 1e3,
    1e5 and 1e6 rods for each integrator.
Writes bench.json and bench.md into the output folder. Rows compared with each other (the
layouts of one lattice, the effect sets) are timed in turn, block by block, so that a slow spell
of a shared machine falls on all of them alike.
"""
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

from tools.shipped import scene_dir  # noqa: E402
from tools.bench_common import _sync, calibrate, lattice_model, steps_for, time_block  # noqa: E402,F401


def add_parser(sub):
    r = sub.add_parser("bench", help="throughput against the NumPy reference in the same run",
                       epilog="example: fpm bench -o out/bench   (fpm bench --quick for a short run; "
                              "git worktree add /tmp/old HEAD~5 && fpm bench --against /tmp/old)")
    r.add_argument("-o", "--output", default="out/bench", help="output folder (default out/bench)")
    r.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "vulkan", "gpu"))
    r.add_argument("--quick", action="store_true", help="small sizes only (a minute)")
    r.add_argument("--repeats", type=int, default=5)
    r.add_argument("--doc", metavar="FILE", help="also write the Markdown report to FILE "
                   "(make perf-doc: docs/performance.md)")
    r.add_argument("--only-end-to-end", action="store_true",
                   help="only the end-to-end table (fpm run against in-process and plain C)")
    r.add_argument("--only-3d", action="store_true",
                   help="only the space-lattice table (3D against 2D rod-updates/s, ~1e6 rods each)")
    r.add_argument("--end-to-end-from", metavar="JSON",
                   help="take the end-to-end table from an earlier `fpm bench --only-end-to-end` "
                        "(its bench_end_to_end.json) instead of measuring it again (make perf-doc: the "
                        "1e3 and 1e6-rod rows beside a --quick run of the rest)")
    r.add_argument("--against", metavar="CHECKOUT",
                   help="only this engine against the one in another checkout (a git worktree of an "
                        "older commit, say), each in a process of its own, block by block in turn")
    r.add_argument("--rounds", type=int, default=40,
                   help="rounds of blocks taken in turn per row, for --against and the end-to-end "
                        "table's interleaved C column (default 40)")
    r.set_defaults(func=cmd_bench)


def time_steps(sim, steps, repeats, budget=0.25):
    """Median seconds per step over `repeats` timed blocks (after a warm-up that compiles)."""
    steps = calibrate(sim, steps, budget)
    return statistics.median(time_block(sim, steps) for _ in range(repeats))


def time_interleaved(sims, steps, repeats):
    """Median seconds per step of each simulation, their blocks taken in turn (round-robin), so
    that a slow spell of a shared machine falls on all of them alike."""
    lengths = [calibrate(sim, steps) for sim in sims]
    times = [[] for _ in sims]
    for _ in range(repeats):
        for k, sim in enumerate(sims):
            times[k].append(time_block(sim, lengths[k]))
    return [statistics.median(t) for t in times]


def numpy_step_time(model, effects, repeats, budget=0.5):
    from engine.core import reference
    st = model.state()
    a, st = reference.initial_accel(model, st, effects)
    t0 = time.perf_counter()
    reference.step(model, st, a, 1e-5, "verlet", effects)
    one = time.perf_counter() - t0
    n = max(1, min(50, int(budget / max(one, 1e-9))))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            st, a, _, _ = reference.step(model, st, a, 1e-5, "verlet", effects)
        times.append((time.perf_counter() - t0) / n)
    return statistics.median(times)


def bench_lattices(sizes, repeats, tmp, log):
    from engine.model.effects import infer_effects
    from engine.core.simulation import Simulation
    from engine.run.stability import auto_dt
    rows = []
    for nx, ny in sizes:
        scene, model, load_s = lattice_model(nx, ny, tmp)
        eff = infer_effects(model)
        dt = auto_dt(model, eff, 1.0)
        # auto, then the others at 2e4 rods and more; "gather" a launch per step (team=0) beside
        # auto's team
        layouts, ran, sims = ["auto"] + (["fused", "atomic", "gather"] if model.n_rods >= 20000 else []), [], []
        for layout in layouts:
            if layout == "fused" and model.n_rods > 100_000:
                continue     # the serial layout is not for 1e6 rods
            sim = Simulation(model, effects=eff, dt=dt, layout=layout, team=0 if layout == "gather" else None)
            if layout_label(sim) not in ran:      # (auto already ran it)
                sims.append(sim)
                ran.append(layout_label(sim))
        for sim, t in zip(sims, time_interleaved(sims, steps_for(model.n_rods), repeats)):
            row = {"rods": model.n_rods, "particles": model.n_particles, "layout": layout_label(sim),
                   "step_s": t, "rod_updates_per_s": model.n_rods / t,
                   "bytes_per_rod": sim.memory_bytes() / model.n_rods, "load_s": load_s}
            rows.append(row)
            log(f"lattice {model.n_rods:>9,} rods  {row['layout']:17s} {row['rod_updates_per_s'] / 1e6:8.1f} M rod-updates/s")
        del sims
        t_np = numpy_step_time(model, eff, min(repeats, 3))
        for row in rows[-len(ran):]:
            row["numpy_step_s"] = t_np
            row["numpy_rod_updates_per_s"] = model.n_rods / t_np
            row["ratio_vs_numpy"] = t_np / row["step_s"]
        log(f"   numpy reference {model.n_rods / t_np / 1e6:8.1f} M rod-updates/s")
    return rows


def bench_discs(sizes, repeats, log):
    from engine.model.scene import parse_scene
    from engine.model.model import build_model
    from engine.model.effects import infer_effects
    from engine.core.simulation import Simulation
    from engine.run.stability import auto_dt
    from tools.scene_gen import disc_box
    rows = []
    for n in sizes:
        half = 5.0 * math.sqrt(n / 1000.0)
        d = disc_box(n, box=(-half, -half, half, half))
        doc = {"format": "fpm-scene/1", "collisions": {"restitution": 1.0},
               "walls": {"box": [-half, -half, half, half], "restitution": 1.0}}
        with tempfile.TemporaryDirectory() as tmp:
            np.savez(os.path.join(tmp, "d.npz"), **d)
            doc["arrays"] = "d.npz"
            model = build_model(parse_scene(doc, os.path.join(tmp, "d.yaml")))
        eff = infer_effects(model)
        for layout in ("auto", "atomic") if n >= 100_000 else ("auto",):   # + the parallel one
            sim = Simulation(model, effects=eff, dt=auto_dt(model, eff, 1.0), layout=layout)
            t = time_steps(sim, steps_for(n, rate=2e7), repeats)
            rows.append({"particles": n, "layout": sim.layout, "step_s": t, "particle_steps_per_s": n / t,
                         "pairs_per_step": int(sim.d.cs.n_pairs[None])})
            log(f"discs {n:>7,}  {sim.layout:7s} {n / t / 1e6:8.2f} M particle-steps/s")
    return rows


def bench_effects(nx, ny, repeats, tmp, log):
    from engine.core.simulation import Simulation
    from engine.run.stability import auto_dt
    scene, model, _ = lattice_model(nx, ny, tmp)
    model = model.with_changes(gravity=np.array([0.0, -9.81]))
    sets = [("rods", {"rods"}), ("rods+plasticity", {"rods", "plasticity"}),
            ("rods+damping", {"rods", "damping"}), ("rods+loads", {"rods", "loads"}),
            ("rods+gravity", {"rods", "gravity"}),
            ("all", {"rods", "plasticity", "damping", "loads", "gravity"})]
    rows, sims = [], []
    for name, eff in sets:
        eff = frozenset(eff)
        sims.append(Simulation(model, effects=eff, dt=auto_dt(model, eff, 1.0)))
    for (name, _), sim, t in zip(sets, sims, time_interleaved(sims, steps_for(model.n_rods), repeats)):
        rows.append({"effects": name, "rods": model.n_rods, "layout": layout_label(sim), "step_s": t,
                     "passes": list(sim.passes)})
        log(f"effects {name:18s} {t * 1e6:8.2f} µs/step")
    del sims
    base = rows[0]["step_s"]
    for r in rows:
        r["relative"] = r["step_s"] / base
    return rows


STARTUP_PHASES = ("import taichi", "ti.init", "import engine", "load + build", "build the step", "first step")
STARTUP_CODE = """import time; t = [time.perf_counter()]; import sys; sys.path.insert(0, {root!r})
import taichi; t.append(time.perf_counter())
from tools.backend import init; init('cpu'); t.append(time.perf_counter())
from engine.model.scene import load_scene; from engine.model.model import build_model
from engine.run.runner import settings_for, make_simulation; t.append(time.perf_counter())
sc = load_scene({scene!r}); m = build_model(sc); st = settings_for(sc, m); t.append(time.perf_counter())
sim = make_simulation(m, st); t.append(time.perf_counter())
sim.advance(1); sim.get_state(); t.append(time.perf_counter())
print(' '.join(repr(b - a) for a, b in zip(t, t[1:])))"""


def _wall(cmd, env=None, timeout=300):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=timeout)
    return time.perf_counter() - t0 if p.returncode == 0 else float("nan")


def bench_startup(log, tmp=None):
    """Where a fresh process's first step goes (warm kernel cache, the best of 3 processes per
    phase), a warm and a cold `fpm run` of a lecture scene (cold: an empty kernel cache), and
    the window's first frame: the wall time of `fpm view SCENE --exit-after 0.001` (start, one
    frame, close) under Xvfb, where xvfb-run is installed."""
    scene = os.path.join(scene_dir(), "two_bar.yaml")
    # the project's modules byte-compiled, as a user's second start finds them (make's install
    # step compiles them; where PYTHONDONTWRITEBYTECODE is set nothing else would)
    subprocess.run([sys.executable, "-m", "compileall", "-q"] + [os.path.join(ROOT, d) for d in ("engine", "render", "tools")],
                   capture_output=True, timeout=300)
    code = STARTUP_CODE.format(root=ROOT, scene=scene)
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
        wall = time.perf_counter() - t0
        if p.returncode == 0:
            runs.append(([float(x) for x in p.stdout.strip().splitlines()[-1].split()], wall))
    phases = {k: min(r[0][i] for r in runs) for i, k in enumerate(STARTUP_PHASES)} if runs else {}
    inside = sum(phases.values()) if phases else float("nan")
    process = min(r[1] for r in runs) if runs else float("nan")
    fpm = [sys.executable, "-m", "tools.cli"]
    warm = min(_wall(fpm + ["run", scene, "--brief"]) for _ in range(2))
    cold_cache = tempfile.mkdtemp(dir=tmp)
    cold = _wall(fpm + ["run", scene, "--brief"], env=dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=cold_cache))
    view = float("nan")
    import shutil
    if shutil.which("xvfb-run"):
        view_scene = os.path.join(scene_dir(), "hyperstatic_square.yaml")
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24"] + fpm + ["view", view_scene, "--exit-after", "0.001"]
        _wall(cmd)                                           # its kernels into the cache
        view = min(_wall(cmd) for _ in range(2))
    log(f"startup: import + first step {inside:.2f} s (" + ", ".join(f"{k} {v:.2f}" for k, v in phases.items())
        + f"; whole process {process:.2f} s, warm cache); fpm run two_bar warm {warm:.2f} s, cold {cold:.2f} s; "
        f"fpm view first frame (start to close) {view:.2f} s")
    return {"import_and_first_step_s": inside, "process_s": process, "phases_s": phases,
            "fpm_run_warm_s": warm, "fpm_run_cold_s": cold, "view_first_frame_s": view}


def bench_realtime(repeats, log):
    from engine.model.model import build_model
    from engine.run.runner import make_simulation, settings_for
    from engine.model.scene import load_scene
    from render.animation import FrameRenderer, make_view
    rows = []
    for name in ("two_bar.yaml", "hyperstatic_square.yaml", "pratt_bridge.yaml", "newtons_cradle.yaml"):
        scene = load_scene(os.path.join(scene_dir(), name))
        model = build_model(scene)
        st = settings_for(scene, model)
        st.stop_equilibrium = False
        sim = make_simulation(model, st)
        sub = 100
        t_step = time_steps(sim, sub, repeats) * sub
        r = FrameRenderer(model, make_view(scene, model, size=(800, 500)), st.effects, "software")
        sim.refresh()
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r.image(sim.get_state(), sim.derived(), sim.t)
            ts.append(time.perf_counter() - t0)
        t_draw = statistics.median(ts)
        fps = 1.0 / (t_step + t_draw)
        rows.append({"scene": name, "rods": model.n_rods, "dt": st.dt, "substeps_per_frame": sub,
                     "advance_ms": t_step * 1e3, "draw_ms": t_draw * 1e3, "fps": fps,
                     "substeps_in_16ms": int(sub * 0.0167 / t_step),
                     "realtime_factor_at_60fps_100sub": 100 * st.dt * 60})
        log(f"realtime {name:26s} 100 substeps {t_step * 1e3:6.2f} ms + draw {t_draw * 1e3:5.2f} ms → {fps:6.0f} fps")
    return rows


def bench_render(repeats, tmp, log):
    """Software at both sizes; GGUI (one window per process, FACTS.md) at 1280×720 only."""
    from engine.model.effects import infer_effects
    from render.frame import View
    from render.ggui import GguiCanvas, vulkan_available
    from render.writer import GifWriter
    from render.animation import FrameRenderer
    rows = []
    ggui = GguiCanvas(1280, 720) if vulkan_available() else None
    for nx, ny in ((6, 5), (18, 18), (41, 40), (58, 57), (182, 182)):     # 1e2, 1e3, 5e3, 1e4, 1e5 rods
        scene, model, _ = lattice_model(nx, ny, tmp)
        state = model.state()
        rng = np.random.default_rng(0)
        derived = {"rod_force": rng.normal(0, 1e3, model.n_rods), "reaction": np.zeros((model.n_particles, 2))}
        for size, be in (((640, 480), "software"), ((1280, 720), "software"), ((640, 480), "raster"),
                         ((1280, 720), "raster"), ((1280, 720), "ggui")):
            if be == "ggui" and ggui is None:
                continue
            # labels on: the frame shows the labels that fit (render/labels.py), at any size
            view = View(scale=1.0, labels=True, width=size[0], height=size[1])
            r = FrameRenderer(model, view, infer_effects(model), "raster" if be == "raster" else "software")
            if be == "ggui":
                r.canvas, r.backend = ggui, "ggui"
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                r.image(state, derived, 0.0)
                ts.append(time.perf_counter() - t0)
            rows.append({"rods": model.n_rods, "size": f"{size[0]}x{size[1]}", "backend": be,
                         "ms_per_frame": statistics.median(ts) * 1e3})
            log(f"render {model.n_rods:>7,} rods {size[0]}x{size[1]} {be:8s} {rows[-1]['ms_per_frame']:7.1f} ms/frame")
    # a 100-frame GIF of a lecture scene at 640×480
    scene, model, _ = lattice_model(6, 5, tmp)
    r = FrameRenderer(model, View(width=640, height=480), infer_effects(model), "software")
    frames = [r.image(model.state(), {"rod_force": np.linspace(-1e3, 1e3, model.n_rods) * k / 100,
                                      "reaction": np.zeros((model.n_particles, 2))}, k * 0.01) for k in range(100)]
    t0 = time.perf_counter()
    w = GifWriter(os.path.join(tmp, "b.gif"), 20)
    for f in frames:
        w.add(f)
    w.close()
    gif_s = time.perf_counter() - t0
    log(f"GIF: 100 frames 640x480 written in {gif_s:.2f} s ({os.path.getsize(os.path.join(tmp, 'b.gif')) / 1024:.0f} KiB)")
    return rows, {"gif_100_frames_s": gif_s, "gif_kib": os.path.getsize(os.path.join(tmp, "b.gif")) / 1024}


E2E_SIZES = [(18, 18), (182, 182), (577, 577)]      # 1,008 / 99,645 / 999,941 rods
E2E_QUICK = [(18, 18), (100, 100)]
C_THREADS = 2            # where the engine runs its parallel layout; 1 where it runs the serial fused one


def layout_label(sim) -> str:
    """The layout as the tables print it: "gather, team of 2" where a team runs the steps."""
    return sim.layout + (f", team of {sim.plan.team}" if sim.plan.team else "")


def compile_c(tmp, shared=False):
    """tools/c_step.c compiled into tmp (OpenMP if the compiler has it), as a program or, with
    `shared`, as a library (tools/bench_turns.py): (path, note)."""
    import shutil
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None, "no C compiler found: plain C reference skipped"
    src = os.path.join(ROOT, "tools", "c_step.c")
    exe = os.path.join(tmp, "libc_step.so" if shared else "c_step")
    lib = ["-shared", "-fPIC"] if shared else []
    for flags, note in ((["-fopenmp"], f"gcc -O3 -march=native -fno-math-errno -fopenmp, {C_THREADS} threads"),
                        ([], "gcc -O3 -march=native -fno-math-errno, no OpenMP: 1 thread")):
        p = subprocess.run([cc, "-O3", "-march=native", "-fno-math-errno", *lib, *flags, "-o", exe, src, "-lm"],
                           capture_output=True, text=True)
        if p.returncode == 0:
            return exe, note
    return None, f"the C reference did not compile: {p.stderr.strip().splitlines()[-1:]}"


def write_c_input(model, path):
    """The lattice in the engine's order (rods sorted by first node), for tools/c_step.c."""
    n, nr = model.n_particles, model.n_rods
    nodes = model.rod_nodes
    o = np.lexsort((nodes[:, 1], nodes[:, 0]))
    first, second = nodes[o, 0], nodes[o, 1]
    csr = lambda ends: np.concatenate([[0], np.cumsum(np.bincount(ends, minlength=n))]).astype(np.int32)
    inv_m = np.where(model.mass > 0, 1.0 / np.where(model.mass > 0, model.mass, 1.0), 0.0)
    with open(path, "wb") as fh:
        for a in (np.array([n, nr], np.int32), model.x0.astype(np.float64), model.v0.astype(np.float64),
                  inv_m, model.external_force(1e30, with_gravity=False), model.support.astype(np.int32),
                  first.astype(np.int32), second.astype(np.int32), model.rest_length[o], model.EA[o],
                  model.damping[o], (model.yield_tension / model.EA)[o],
                  (model.yield_compression / model.EA)[o], csr(first), csr(second),
                  np.argsort(second, kind="stable").astype(np.int32)):
            fh.write(np.ascontiguousarray(a).tobytes())


def c_step_time(exe, data, steps, integrator, dt, threads, wait="active"):
    """Seconds per step of the plain C reference. `wait`: how OpenMP's idle workers wait between
    the two loops of a step — "active" (spinning: libgomp's default for a while) or "passive"
    (asleep on a futex: the way Taichi's CPU thread pool waits)."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OMP_WAIT_POLICY=wait.upper())
    p = subprocess.run([exe, data, str(steps), integrator, repr(dt)], capture_output=True, text=True,
                       env=env, timeout=600)
    return float(p.stdout.split()[0]) if p.returncode == 0 else float("nan")


def runner_overhead(sim, model, st, steps):
    """Seconds per step of `advance` alone and of the runner's `run` (checks, snapshots, the
    final result) over the same `steps`, in this process, in turn, the faster of two each."""
    from engine.run.runner import run
    st.duration = steps * st.dt
    adv, full = [], []
    for _ in range(2):
        sim.set_state(model.state())
        sim.reset_ledgers()
        t0 = time.perf_counter()
        sim.advance(steps)
        _sync()
        adv.append((time.perf_counter() - t0) / steps)
        sim.set_state(model.state())
        sim.reset_ledgers()
        t0 = time.perf_counter()
        out = run(sim, st)
        full.append((time.perf_counter() - t0) / out.steps)
    return min(adv), min(full)


def fpm_run_wall(scene, dt, steps, integrator):
    """Wall seconds of one `fpm run --brief` of `steps` steps in a fresh process."""
    cmd = [sys.executable, "-m", "tools.cli", "run", scene, "--brief", "--dt", repr(dt),
           "--duration", repr(steps * dt), "--integrator", integrator]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=1200)
    wall = time.perf_counter() - t0
    res = json.loads(p.stdout) if p.returncode == 0 else {}
    if res.get("steps") != steps or res.get("status") != "completed":
        raise RuntimeError(f"fpm run {scene}: exit {p.returncode}, status {res.get('status')}, "
                           f"steps {res.get('steps')} of {steps}: {p.stderr.strip()[-300:]}")
    return wall, res


def _median_range(values):
    v = [x for x in values if x == x]
    return (statistics.median(v), min(v), max(v)) if v else (float("nan"),) * 3


def bench_end_to_end(sizes, repeats, tmp, log, seconds=4.0, rounds=3, turns=40):
    """`fpm run` end to end against in-process and plain C. Per row, `rounds` rounds, each one
    in-process block of as many steps as the long run has beyond the short one (from the initial
    state, as the runs start), the short and the long `fpm run`, and the C reference, taken in turn: every
    rate and ratio of the row is the median over the rounds (a slow spell of a shared host falls
    on one round, not on one column), with its range. Where the engine runs in parallel, also
    the engine against the C library in `turns` rounds of ~0.1 s blocks, each side in a worker
    process (tools/bench_turns.py): the ratio this machine's drift cannot blur."""
    from engine.model.effects import infer_effects
    from engine.run.runner import make_simulation, settings_for
    from engine.run.stability import auto_dt
    from tools import bench_turns
    from tools import bench_memory
    exe, note = compile_c(tmp)
    lib = compile_c(tmp, shared=True)[0] if exe else None
    log(f"end to end: C reference: {note}")
    bw = bench_memory.bandwidth(tmp, threads=C_THREADS)
    if bw:
        log(f"end to end: memory bandwidth on {bw['threads']} threads: copy {bw['copy_GBps']:.1f} GB/s, "
            f"triad {bw['triad_GBps']:.1f} GB/s (tools/bandwidth.c)")
    rows = []
    for nx, ny in sizes:
        scene, model, _ = lattice_model(nx, ny, tmp, load=0.1, fy=2.0e5, damping=2.0e3)
        path = os.path.join(tmp, "lat.yaml")
        data = os.path.join(tmp, "lat.bin")
        if exe:
            write_c_input(model, data)
        dt = auto_dt(model, infer_effects(model), 1.0)
        delta = int(max(200, min(400_000, seconds * 1.5e8 / model.n_rods)))
        short = max(20, delta // 5)
        for integ in ("verlet", "taylor2", "euler"):
            st = settings_for(scene, model, dt=dt, integrator=integ)
            sim = make_simulation(model, st)
            layout, team, label = sim.layout, sim.plan.team, layout_label(sim)
            threads = 1 if layout == "fused" else C_THREADS
            t_adv, t_run = runner_overhead(sim, model, st, max(short, delta // 2))
            calibrate(sim, steps_for(model.n_rods), 0.25)      # compiled and warm
            other = C_THREADS if threads == 1 else 1          # the C on the other thread count too
            per = {k: [] for k in ("in", "e2e", "c", "c_passive", "c_other", "run_in", "run_c", "run_cp", "run_cbest")}
            for _ in range(rounds):
                sim.set_state(model.state())
                sim.reset_ledgers()
                # in-process over as many steps as the two runs differ by, from the same start:
                # a long average beside a long average (a best-of-two short block read ~15% high)
                t_in = time_block(sim, delta)
                w1 = fpm_run_wall(path, dt, short, integ)[0]
                w2 = fpm_run_wall(path, dt, short + delta, integ)[0]
                t_e2e = (w2 - w1) / delta
                c_steps = max(short, delta // 2)
                t_c = c_step_time(exe, data, c_steps, integ, dt, threads) if exe else float("nan")
                t_cp = (c_step_time(exe, data, c_steps, integ, dt, threads, "passive")
                        if exe and threads > 1 else float("nan"))
                t_co = c_step_time(exe, data, c_steps, integ, dt, other) if exe else float("nan")
                for k, v in (("in", t_in), ("e2e", t_e2e), ("c", t_c), ("c_passive", t_cp), ("c_other", t_co)):
                    per[k].append(model.n_rods / v if v > 0 else float("nan"))
                per["run_cbest"].append(min(t_c, t_co) / t_e2e)
                per["run_in"].append(t_in / t_e2e)
                per["run_c"].append(t_c / t_e2e)
                per["run_cp"].append(t_cp / t_e2e)
            del sim
            turn = (bench_turns.against_c(lib, data, {"lattice": [nx, ny], "integrator": integ, "dt": dt},
                                          turns, threads) if lib and threads > 1 else None)
            med = {k: _median_range(v) for k, v in per.items()}
            row = {"rods": model.n_rods, "particles": model.n_particles, "integrator": integ,
                   "layout": label, "team": team, "steps_short": short, "steps_long": short + delta, "rounds": rounds,
                   "in_process_rod_updates_per_s": med["in"][0],
                   "runner_overhead": t_run / t_adv - 1.0,
                   "fpm_run_rod_updates_per_s": med["e2e"][0],
                   "c_rod_updates_per_s": med["c"][0], "c_passive_rod_updates_per_s": med["c_passive"][0],
                   "c_note": note, "c_threads": threads,
                   "run_vs_in_process": med["run_in"][0], "run_vs_in_process_range": med["run_in"][1:],
                   "run_vs_c": med["run_c"][0], "run_vs_c_range": med["run_c"][1:],
                   "run_vs_c_passive": med["run_cp"][0],
                   "c_other_threads": other, "c_other_rod_updates_per_s": med["c_other"][0],
                   "run_vs_best_c": med["run_cbest"][0], "run_vs_best_c_range": med["run_cbest"][1:],
                   "per_round": per}
            row["bandwidth"] = bw
            row["engine_bytes_per_rod"] = bench_memory.engine_bytes_per_rod(
                layout, integ, model.n_particles, model.n_rods, team=bool(team))
            row["c_bytes_per_rod"] = bench_memory.c_bytes_per_rod(model.n_particles, model.n_rods)
            row["run_bandwidth_fraction"], row["memory_limit_rod_updates_per_s"] = bench_memory.fraction_and_limit(
                row["fpm_run_rod_updates_per_s"], row["engine_bytes_per_rod"], bw)
            row["c_bandwidth_fraction"], row["c_memory_limit_rod_updates_per_s"] = bench_memory.fraction_and_limit(
                row["c_rod_updates_per_s"], row["c_bytes_per_rod"], bw)
            if turn:
                row["in_turn_vs_c"] = turn["ratio"]
                row["in_turn_vs_c_quartiles"] = turn["ratio_quartiles"]
                row["in_turn_rounds"] = turn["rounds"]
                row["run_vs_c_via_in_turn"] = row["run_vs_in_process"] * turn["ratio"]
            rows.append(row)
            log(f"end to end {model.n_rods:>9,} rods {integ:7s} {layout:6s} fpm run "
                f"{row['fpm_run_rod_updates_per_s'] / 1e6:7.1f}  in-process {row['in_process_rod_updates_per_s'] / 1e6:7.1f}"
                f"  C {row['c_rod_updates_per_s'] / 1e6:7.1f} M rod-updates/s  (medians of {rounds} rounds: run/in-process "
                f"{row['run_vs_in_process']:.2f} [{med['run_in'][1]:.2f}–{med['run_in'][2]:.2f}], run/C "
                f"{row['run_vs_c']:.2f} [{med['run_c'][1]:.2f}–{med['run_c'][2]:.2f}]"
                + (f", run/C-passive {row['run_vs_c_passive']:.2f}" if threads > 1 else "")
                + (f"; engine/C in turn {turn['ratio']:.3f} [{turn['ratio_quartiles'][0]:.3f}–"
                   f"{turn['ratio_quartiles'][1]:.3f}]" if turn else "")
                + f"; runner bookkeeping in-process {100 * row['runner_overhead']:+.1f}%)")
    return rows


def machine():
    import platform
    info = {"python": platform.python_version(), "machine": platform.machine(), "cores": os.cpu_count()}
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
        info["memory_gib"] = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30, 1)
    except (OSError, ValueError):
        pass
    import taichi
    info["taichi"] = taichi.__version__
    info["commit"] = _commit()
    info["date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    try:
        info["load_average"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        pass
    return info


def _commit():
    """The checkout's commit (with '+changes' when the tree differs from it), or 'unknown'."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, timeout=10)
        if head.returncode:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return head.stdout.strip() + ("+changes" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _num(x, fmt=".1f"):
    return "–" if x != x else format(x, fmt)


def _in_turn(r):
    if "in_turn_vs_c" not in r:
        return "–"
    q = r["in_turn_vs_c_quartiles"]
    return f"{r['in_turn_vs_c']:.3f} [{q[0]:.3f}–{q[1]:.3f}]"


def markdown_end_to_end(res) -> list:
    out = []
    if res.get("end_to_end"):
        rows = res["end_to_end"]
        em = res.get("end_to_end_machine")
        if em:
            out += ["", f"The end-to-end tables come from `fpm bench --only-end-to-end` on {em.get('date', '?')} at commit "
                    f"{em.get('commit', '?')}" + (f" (load average at its start {em['load_average'][0]:.2f})"
                                                  if em.get("load_average") else "") + "."]
        out += ["", f"End to end: `fpm run --brief` from the difference of two runs ({rows[0]['c_note']} "
                "for the plain C step, 1 thread beside the serial fused layout). Each row: "
                f"{rows[0].get('rounds', 1)} rounds of in-process block (as many steps as the long run's extra ones), short run, long run and C taken in turn; "
                "medians over the rounds, the ratios' range in brackets. C-passive: the same C with OpenMP's "
                "workers asleep between the loops (OMP_WAIT_POLICY=passive), the way Taichi's thread pool waits. "
                "Runner bookkeeping: `run()` (its start and result included) against `advance()` alone over the same steps, in-process. "
                "Engine / C in turn: the engine's `advance` against the C step built as a library, each in a worker process, "
                f"{rows[0].get('in_turn_rounds', 0)} rounds of ~0.1 s blocks taken in turn (tools/bench_turns.py), the median "
                "of the per-round ratios with quartiles; run / C via it: run / in-process × that ratio:", "",
                "| rods | integrator | layout | fpm run M/s | in-process M/s | plain C M/s (threads) | C-passive M/s | run / in-process | run / C | runner bookkeeping | engine / C in turn | run / C via it |",
                "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        def rng(r, key):
            lo_hi = r.get(key + "_range")
            return f" [{lo_hi[0]:.2f}–{lo_hi[1]:.2f}]" if lo_hi else ""
        out += [f"| {r['rods']:,} | {r['integrator']} | {r['layout']} | {r['fpm_run_rod_updates_per_s'] / 1e6:.1f} | "
                f"{r['in_process_rod_updates_per_s'] / 1e6:.1f} | {r['c_rod_updates_per_s'] / 1e6:.1f} ({r['c_threads']}) | "
                f"{_num(r.get('c_passive_rod_updates_per_s', float('nan')) / 1e6)} | "
                f"{r['run_vs_in_process']:.2f}{rng(r, 'run_vs_in_process')} | {r['run_vs_c']:.2f}{rng(r, 'run_vs_c')} | "
                f"{100 * r.get('runner_overhead', float('nan')):+.1f}% | {_in_turn(r)} | "
                f"{_num(r.get('run_vs_c_via_in_turn', float('nan')), '.2f')} |"
                for r in rows]
        bw = rows[0].get("bandwidth")
        if bw:
            out += ["", f"What the memory allows: STREAM triad {bw['triad_GBps']:.1f} GB/s, copy {bw['copy_GBps']:.1f} GB/s "
                    f"on {bw['threads']} threads (tools/bandwidth.c, the best of 10). Bytes per rod-update: a count of "
                    "the arrays each loop of the step reads and writes (tools/bench_memory.py: each once per loop, a write "
                    "also allocated). % of triad: the rate × those bytes over the triad bandwidth (over 100%: the step "
                    "runs from the caches, the core is the limit); the memory's limit: triad / bytes.", "",
                    "| rods | integrator | layout | C on the other thread count M/s (threads) | run / the faster C | bytes/rod-update engine | C | fpm run % of triad | C % of triad | memory's limit, engine M/s | C M/s |",
                    "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
            out += [f"| {r['rods']:,} | {r['integrator']} | {r['layout']} | "
                    f"{_num(r['c_other_rod_updates_per_s'] / 1e6)} ({r['c_other_threads']}) | "
                    f"{r['run_vs_best_c']:.2f}{rng(r, 'run_vs_best_c')} | {r['engine_bytes_per_rod']:.0f} | "
                    f"{r['c_bytes_per_rod']:.0f} | {_num(100 * r['run_bandwidth_fraction'], '.0f')}% | "
                    f"{_num(100 * r['c_bandwidth_fraction'], '.0f')}% | {_num(r['memory_limit_rod_updates_per_s'] / 1e6)} | "
                    f"{_num(r['c_memory_limit_rod_updates_per_s'] / 1e6)} |" for r in rows]
    return out


def markdown(res):
    m = res["machine"]
    load = m.get("load_average")
    out = ["# Performance", "",
           f"Written by `{res.get('command', 'fpm bench')}` on {m.get('date', '?')} at commit {m.get('commit', '?')}"
           + (f"; load average at the start {load[0]:.2f} (1 min)" if load else "") + ". Every number below is "
           "from that one run: rerun it on your machine rather than compare with these.", "",
           f"Machine: {m.get('cpu', '?')}, {m['cores']} cores, {m.get('memory_gib', '?')} GiB, "
           f"Python {m['python']}, Taichi {m['taichi']}, arch {res['arch']} (ran on {res.get('ran_on', '?')}), f64. Medians of {res['repeats']} runs.", "",
           "| rods | particles | layout | M rod-updates/s | NumPy M/s | × NumPy | bytes/rod | scene load [s] |",
           "|---:|---:|---|---:|---:|---:|---:|---:|"]
    for r in res["lattices"]:
        out.append(f"| {r['rods']:,} | {r['particles']:,} | {r['layout']} | {r['rod_updates_per_s'] / 1e6:.1f} | "
                   f"{r['numpy_rod_updates_per_s'] / 1e6:.1f} | {r['ratio_vs_numpy']:.1f} | {r['bytes_per_rod']:.0f} | {r['load_s']:.2f} |")
    from tools.bench3d import markdown_3d
    out += markdown_3d(res.get("lattice3d") or [])
    out += ["", "| discs | layout | M particle-steps/s | candidate pairs per step |", "|---:|---|---:|---:|"]
    out += [f"| {r['particles']:,} | {r['layout']} | {r['particle_steps_per_s'] / 1e6:.2f} | {r['pairs_per_step']:,} |"
            for r in res["discs"]]
    out += markdown_end_to_end(res)
    for key in ("effects", "effects_large"):
        if not res.get(key):
            continue
        rows = res[key]
        out += ["", f"Per-effect cost ({rows[0]['rods']:,}-rod lattice, {rows[0]['layout']} layout; passes: the loops of one step, "
                "stages sharing a loop joined by +):", "",
                "| effects | µs/step | relative | M rod-updates/s | passes |", "|---|---:|---:|---:|---|"]
        out += [f"| {r['effects']} | {r['step_s'] * 1e6:.2f} | {r['relative']:.2f} | {r['rods'] / r['step_s'] / 1e6:.1f} | "
                f"{', '.join(r['passes'])} |" for r in rows]
    s = res["startup"]
    out += ["", f"Start-up (import + first step, warm kernel cache, the modules byte-compiled): {s['import_and_first_step_s']:.2f} s; whole process {s['process_s']:.2f} s."]
    if s.get("phases_s"):
        out += ["", "| " + " | ".join(s["phases_s"]) + " | `fpm run` two_bar, warm | the same, cold cache | `fpm view` to its first frame |",
                "|" + "---:|" * (len(s["phases_s"]) + 3),
                "| " + " | ".join(f"{v:.2f} s" for v in s["phases_s"].values())
                + f" | {s['fpm_run_warm_s']:.2f} s | {s['fpm_run_cold_s']:.2f} s | {_num(s['view_first_frame_s'], '.2f')} s |"]
    out += [""]
    out += ["| lecture scene | rods | dt [s] | 100 substeps [ms] | draw [ms] | fps | substeps in 16.7 ms |",
            "|---|---:|---:|---:|---:|---:|---:|"]
    out += [f"| {r['scene']} | {r['rods']} | {r['dt']:.3g} | {r['advance_ms']:.2f} | {r['draw_ms']:.2f} | {r['fps']:.0f} | {r['substeps_in_16ms']:,} |"
            for r in res["realtime"]]
    if res.get("render"):
        out += ["", "| rods | size | backend | ms/frame |", "|---:|---|---|---:|"]
        out += [f"| {r['rods']:,} | {r['size']} | {r['backend']} | {r['ms_per_frame']:.1f} |" for r in res["render"]]
        g = res["gif"]
        out += ["", f"GIF: 100 frames at 640×480 written in {g['gif_100_frames_s']:.2f} s ({g['gif_kib']:.0f} KiB)."]
    if res.get("accuracy"):
        from tools.accuracy import bench_markdown
        out += [""] + bench_markdown(res["accuracy"])
    return "\n".join(out) + "\n"


def cmd_bench(args):
    from tools.backend import init
    from tools.backend import actual_arch
    init(args.arch)
    ran_on = actual_arch()
    if args.arch != "cpu" and ran_on in ("x64", "arm64"):
        print(f"fpm bench: no {args.arch} backend on this machine; Taichi fell back to the CPU ({ran_on})",
              file=sys.stderr)
    os.makedirs(args.output, exist_ok=True)
    log = lambda s: print(s, file=sys.stderr, flush=True)
    rep = max(1, args.repeats)
    sizes = [(18, 18), (100, 100)] if args.quick else [(18, 18), (100, 100), (577, 577), (1000, 1000)]
    discs = [1000, 10000] if args.quick else [1000, 10000, 100000]
    with tempfile.TemporaryDirectory() as tmp:
        res = {"arch": args.arch, "ran_on": ran_on, "repeats": rep, "machine": machine()}
        if args.against:
            from tools import bench_turns
            if not any(os.path.isfile(os.path.join(args.against, "engine", *p, "simulation.py"))
                       for p in (("core",), ())):
                print(f"fpm bench: --against {args.against}: not a checkout of FPM Studio "
                      "(no engine/core/simulation.py there)", file=sys.stderr)
                return 2
            rows = bench_turns.AGAINST_QUICK if args.quick else bench_turns.AGAINST_ROWS
            res["against"] = {"other": os.path.abspath(args.against),
                              "rows": bench_turns.against(args.against, rows, max(2, args.rounds), log)}
            with open(os.path.join(args.output, "bench_against.md"), "w") as fh:
                fh.write("\n".join(bench_turns.markdown_against(res["against"]["rows"], args.against)).lstrip() + "\n")
            with open(os.path.join(args.output, "bench_against.json"), "w") as fh:
                json.dump(res, fh, indent=1)
            log(f"fpm bench: wrote {args.output}/bench_against.json and .md")
            return 0
        if args.only_end_to_end:
            res["end_to_end"] = bench_end_to_end(E2E_QUICK if args.quick else E2E_SIZES, rep, tmp, log,
                                                 seconds=1.5 if args.quick else 4.0, turns=max(2, args.rounds))
            with open(os.path.join(args.output, "bench_end_to_end.md"), "w") as fh:
                fh.write("\n".join(markdown_end_to_end(res)) + "\n")
            with open(os.path.join(args.output, "bench_end_to_end.json"), "w") as fh:
                json.dump(res, fh, indent=1)
            log(f"fpm bench: wrote {args.output}/bench_end_to_end.json and .md")
            return 0
        from tools import bench3d
        if args.only_3d:
            res["lattice3d"] = bench3d.bench_3d(bench3d.QUICK if args.quick else bench3d.SIZES, rep, tmp, log)
            with open(os.path.join(args.output, "bench_3d.md"), "w") as fh:
                fh.write("\n".join(bench3d.markdown_3d(res["lattice3d"])).lstrip() + "\n")
            with open(os.path.join(args.output, "bench_3d.json"), "w") as fh:
                json.dump(res, fh, indent=1)
            log(f"fpm bench: wrote {args.output}/bench_3d.json and .md")
            return 0
        res["lattices"] = bench_lattices(sizes, rep, tmp, log)
        res["lattice3d"] = bench3d.bench_3d(bench3d.QUICK if args.quick else bench3d.SIZES, rep, tmp, log)
        res["discs"] = bench_discs(discs, rep, log)
        res["effects"] = bench_effects(18, 18, rep, tmp, log)
        if not args.quick:
            res["effects_large"] = bench_effects(577, 577, rep, tmp, log)
        res["startup"] = bench_startup(log, tmp)
        if args.end_to_end_from:
            with open(args.end_to_end_from) as fh:
                earlier = json.load(fh)
            res["end_to_end"], res["end_to_end_machine"] = earlier["end_to_end"], earlier["machine"]
        else:
            res["end_to_end"] = bench_end_to_end(E2E_QUICK if args.quick else E2E_SIZES, rep, tmp, log,
                                                 seconds=1.5 if args.quick else 4.0, turns=max(2, args.rounds))
        res["realtime"] = bench_realtime(rep, log)
        from tools import accuracy
        res["accuracy"] = accuracy.bench_row(log, quick=args.quick)
        if not args.quick:
            res["render"], res["gif"] = bench_render(rep, tmp, log)
    with open(os.path.join(args.output, "bench.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    res["command"] = "fpm bench" + (" --quick" if args.quick else "") + (f" --repeats {rep}" if rep != 5 else "")
    with open(os.path.join(args.output, "bench.md"), "w") as fh:
        fh.write(markdown(res))
    if args.doc:
        from engine.run.result import write_atomic
        write_atomic(args.doc, markdown(res))
        log(f"fpm bench: wrote {args.doc}")
    log(f"fpm bench: wrote {args.output}/bench.json and bench.md")
    return 0
