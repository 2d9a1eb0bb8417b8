"""`fpm accuracy`: what accuracy costs in time.

Sweeps dt (from the stable limit down by decades), integrator (taylor2, verlet, euler) and
precision (f64, f32) over reference problems with exact answers:
  oscillator  rod–mass, phase error |x − A cos ωt|/A after 40.25 periods (closed form);
  two_bar     statically determinate truss, max rod-force error vs direct stiffness;
  square      hyperstatic square at 200 kN (indeterminate, elastic), idem;
  collision   Table 2 case vi, max velocity error vs eqs. 8–9;
  plastic     an elastic rod beside a yielding one, loaded past yield and unloaded: the residual
              plastic strain vs its closed form.
Wall time is the time of the steps only (kernels compiled before timing). Writes
accuracy.csv, accuracy.md and accuracy.png (matplotlib) into the output folder.
"""
import csv
import math
import os
import sys
import time

import numpy as np

INTEGRATORS = ("verlet", "euler", "taylor2")
PERIODS = 40.25      # oscillator: long enough for measurable wall times; sin(ωt) = 1 at the end
PRECISIONS = ("f64", "f32")


def add_parser(sub):
    r = sub.add_parser("accuracy", help="what accuracy costs in time: table + chart",
                       epilog="example: fpm accuracy -o out/accuracy")
    r.add_argument("-o", "--output", default="out/accuracy", help="output folder (default out/accuracy)")
    r.add_argument("--quick", action="store_true", help="fewer dt values (for tests)")
    r.set_defaults(func=cmd_accuracy)


def _timed_run(sim, st, model):
    """Run once briefly so every kernel is compiled, restore the start, then time the real run."""
    from engine.runner import run
    import copy
    warm = copy.copy(st)
    warm.duration = 3 * st.dt
    run(sim, warm)
    sim.set_state(model.state())
    sim.reset_ledgers()
    t0 = time.perf_counter()
    out = run(sim, st)
    return out, time.perf_counter() - t0


def _timed_advance(sim, n):
    sim.advance(1)                       # compile + prime outside the timing
    t0 = time.perf_counter()
    sim.advance(n - 1)
    return time.perf_counter() - t0


def oscillator(integrator, precision, frac):
    from engine.scene import parse_scene
    from engine.model import build_model
    from engine.simulation import Simulation
    k, m_, L, A = 1e4, 1.0, 1.0, 1e-3
    doc = {"format": "fpm-scene/1", "particles": [{"id": "A", "pos": [0, 0], "support": ["x", "y"]},
           {"id": "B", "pos": [L, 0], "mass": m_, "support": ["y"]}],
           "rods": [{"id": "AB", "nodes": ["A", "B"], "EA": k * L}]}
    model = build_model(parse_scene(doc, "osc.yaml"))
    w = math.sqrt(k / m_)
    dt = frac * 2 / w
    sim = Simulation(model, integrator=integrator, precision=precision, dt=dt)
    st = model.state()
    st.x[1, 0] = L + A
    sim.set_state(st)
    n = max(2, round(PERIODS * 2 * math.pi / w / dt))
    wall = _timed_advance(sim, n)
    s = sim.get_state()
    err = abs(s.x[1, 0] - L - A * math.cos(w * n * dt)) / A
    return dt, n, wall, err


def truss(name, factor, integrator, precision, frac):
    from engine import statics
    from engine.model import build_model
    from engine.runner import make_simulation, settings_for
    from engine.scene import load_scene
    scene = load_scene(os.path.join(_scenes(), name))
    model = build_model(scene)
    model = model.with_changes(load_force=model.load_force * factor)
    st = settings_for(scene, model, integrator=integrator, precision=precision)
    st.dt = st.dt * frac / 0.5          # frac of the critical bound (auto is 0.5)
    st.tolerance = 1e-9
    sim = make_simulation(model, st)
    out, wall = _timed_run(sim, st, model)
    N = statics.solve(model)["N"]
    err = float(np.abs(out.derived["rod_force"] - N).max() / np.abs(N).max())
    if out.status == "diverged" or not math.isfinite(err):
        err = float("nan")
    return st.dt, out.steps, wall, err


def collision(integrator, precision, frac):
    from engine.model import build_model
    from engine.runner import make_simulation, settings_for
    from engine.scene import load_scene
    scene = load_scene(os.path.join(_scenes(), "collision_vi.yaml"))
    model = build_model(scene)
    st = settings_for(scene, model, integrator=integrator, precision=precision)
    st.dt *= frac / 0.5
    sim = make_simulation(model, st)
    out, wall = _timed_run(sim, st, model)
    th = 0.524105
    n = np.array([math.cos(th), math.sin(th)])
    exact = np.array([np.array([5.0, 0]) - 5 * math.cos(th) * n, 5 * math.cos(th) * n])
    return st.dt, out.steps, wall, float(np.abs(out.state.v - exact).max() / 5.0)


def plastic(integrator, precision, frac):
    """Rods 1 (elastic, EA1) and 2 (EA2, yield Fy) in parallel between A (pinned) and B; the load
    at B rises to Pmax then returns to 0. Exact: εp2 = (Pmax − Fy)/EA1 − Fy/EA2."""
    from engine.model import build_model
    from engine.runner import RunSettings, make_simulation
    from engine.effects import infer_effects
    from engine.scene import parse_scene
    from engine.stability import critical_dt
    EA1, EA2, Fy, Pmax = 1e6, 2e6, 1e3, 2e3
    doc = {"format": "fpm-scene/1", "particles": [
        {"id": "A", "pos": [0, 0], "support": ["x", "y"]}, {"id": "B", "pos": [1, 0], "mass": 1.0, "support": ["y"]}],
        "rods": [{"id": "R1", "nodes": ["A", "B"], "EA": EA1, "damping": 600.0},
                 {"id": "R2", "nodes": ["A", "B"], "EA": EA2, "yield_tension": Fy, "yield_compression": Fy, "damping": 600.0}],
        "loads": [{"node": "B", "force": [Pmax, 0], "schedule": [[0, 0], [1, 1], [2, 0], [3, 0]]}]}
    model = build_model(parse_scene(doc, "plastic.yaml"))
    eff = infer_effects(model)
    dt = frac * critical_dt(model, eff).dt
    st = RunSettings(dt=dt, integrator=integrator, precision=precision, duration=3.0,
                     stop_equilibrium=False, tolerance=1e-9, effects=eff)
    sim = make_simulation(model, st)
    out, wall = _timed_run(sim, st, model)
    exact = (Pmax - Fy) / EA1 - Fy / EA2
    err = abs(out.state.eps_p[1] - exact) / exact
    return dt, out.steps, wall, float(err) if out.status != "diverged" else float("nan")


def _scenes():
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.join(here, "scenes")


PROBLEMS = {
    "oscillator": oscillator,
    "two_bar": lambda i, p, f: truss("two_bar.yaml", 1.0, i, p, f),
    # 2.6 kN: strains ~1e-5, so the large-displacement (geometric) deviation from the linear
    # direct-stiffness answer stays below 1e-5 and the error shown is the integrator's
    "square": lambda i, p, f: truss("hyperstatic_square.yaml", 0.01, i, p, f),
    "collision": collision,
    "plastic": plastic,
}


def study(fracs=(0.5, 0.05, 0.005, 0.0005), problems=PROBLEMS, progress=None):
    rows = []
    total = len(problems) * len(INTEGRATORS) * len(PRECISIONS) * len(fracs)
    k = 0
    for pname, fn in problems.items():
        for integ in INTEGRATORS:
            for prec in PRECISIONS:
                for f in fracs:
                    if (pname in ("two_bar", "square", "plastic") and f < 0.005) or \
                            (pname == "collision" and f not in (fracs[0], fracs[-1])):
                        k += 1
                        continue          # statics: dt below 1% of the limit only costs time;
                        # collisions: the error does not depend on dt (contact instant solved)
                    dt, n, wall, err = fn(integ, prec, f)
                    rows.append({"problem": pname, "integrator": integ, "precision": prec,
                                 "dt_fraction": f, "dt": dt, "steps": n, "wall_s": wall, "error": err})
                    k += 1
                    if progress:
                        progress(k / total, 0.0)
    return rows


def observed_order(rows, integ, prec="f64"):
    pts = [(r["dt"], r["error"]) for r in rows if r["problem"] == "oscillator" and r["integrator"] == integ
           and r["precision"] == prec and r["error"] > 0 and math.isfinite(r["error"]) and r["error"] < 0.5]
    if len(pts) < 2:
        return float("nan")
    pts = sorted(pts)[:2]        # the two smallest dt: the asymptotic range
    return float(np.log10(pts[1][1] / pts[0][1]) / np.log10(pts[1][0] / pts[0][0]))


def write_outputs(rows, folder):
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "accuracy.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["| problem | integrator | precision | dt / critical | dt [s] | steps | wall [ms] | error |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        err = "diverged" if not math.isfinite(r["error"]) else f"{r['error']:.2e}"
        lines.append(f"| {r['problem']} | {r['integrator']} | {r['precision']} | {r['dt_fraction']:g} | "
                     f"{r['dt']:.3g} | {r['steps']} | {r['wall_s'] * 1e3:.2f} | {err} |")
    orders = {i: observed_order(rows, i) for i in INTEGRATORS}
    lines += ["", "Observed order on the oscillator (log error ratio over the two smallest dt, f64): "
              + ", ".join(f"{i} {o:.2f}" for i, o in orders.items())]
    with open(os.path.join(folder, "accuracy.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    chart(rows, os.path.join(folder, "accuracy.png"), orders)
    return orders


def chart(rows, path, orders):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    styles = {"verlet": "C0", "euler": "C1", "taylor2": "C3"}
    for ax, prob, title in zip(axes, ("oscillator", "square", "plastic"),
                               ("rod–mass oscillator: phase error after 40.25 periods\n(taylor2 at large dt blows up, off the top)",
                                "hyperstatic square (elastic): force error",
                                "elastic + yielding rod: residual plastic strain\n(dt-independent part: dynamic vs quasi-static)")):
        for integ in INTEGRATORS:
            for prec, ls in (("f64", "-"), ("f32", "--")):
                pts = sorted(((r["wall_s"], r["error"], -r["dt"]) for r in rows if r["problem"] == prob and
                             r["integrator"] == integ and r["precision"] == prec and math.isfinite(r["error"])
                             and r["error"] > 0), key=lambda p: p[2])     # in dt order
                if pts:
                    lab = f"{integ} {prec}" + (f" (order {orders[integ]:.2f})" if prob == "oscillator" and prec == "f64" else "")
                    ax.plot([p[0] * 1e3 for p in pts], [p[1] for p in pts], ls, marker="o", color=styles[integ], label=lab)
        ax.set_xscale("log")
        ax.set_yscale("log")
        if prob == "oscillator":
            ax.set_ylim(top=10)          # taylor2 near the limit grows by 1e22: off the chart
        ax.set_xlabel("wall time of the steps [ms]")
        ax.set_ylabel("relative error")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("What accuracy costs in time (dt from the stable limit down by decades; dashed: f32)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def cmd_accuracy(args):
    from tools.backend import init
    from tools.cli import progress_printer
    init("cpu")
    t0 = time.perf_counter()
    fracs = (0.5, 0.05) if args.quick else (0.5, 0.05, 0.005, 0.0005)
    rows = study(fracs, progress=progress_printer("fpm accuracy"))
    orders = write_outputs(rows, args.output)
    print(f"fpm accuracy: {len(rows)} runs in {time.perf_counter() - t0:.0f} s → {args.output}/accuracy.md, "
          f"accuracy.csv, accuracy.png; observed orders: "
          + ", ".join(f"{k} {v:.2f}" for k, v in orders.items()), file=sys.stderr)
    return 0
