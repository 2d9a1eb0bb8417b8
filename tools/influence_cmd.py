"""`fpm influence`: the influence line of a rod force for a unit downward load travelling along
a path (docs/files.md): engine runs beside the direct-stiffness line, JSON and a plot."""
import os
import sys
import time

import numpy as np

QUIET_SECONDS = 2.0     # piped output: no progress lines for a run this short
STEP = 0.1              # piped output: a line at every 10% of the positions


def add_parser(sub):
    import argparse
    r = sub.add_parser("influence", help="influence line of a rod force (a beam's moment or shear) for a unit moving load",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  fpm influence scenes/pratt_bridge.yaml --rod U1L2 --path L0,L1,L2,L3,L4 "
                              "--png inf.png --envelope\n"
                              "  fpm influence scenes/propped_cantilever.yaml --rod AC --quantity moment --end A "
                              "--path A,C,M,E,B --png clamp.png")
    r.add_argument("scene")
    r.add_argument("--rod", required=True, help="the rod whose force is plotted")
    r.add_argument("--quantity", default="axial", choices=("axial", "moment", "shear"),
                   help="axial force (default; any rod), or on a beam (type: beam) its end moment "
                        "[N m per N, counter-clockwise on the beam's end] or its shear [N/N]")
    r.add_argument("--end", help="with --quantity moment: the beam's end, start or end (its nodes' order), "
                                 "or the id of that end's particle")
    r.add_argument("--path", required=True, help="particle ids the unit load travels along, e.g. L0,L1,L2")
    r.add_argument("-o", "--output", help="fpm-influence/1 JSON file (default: stdout)")
    r.add_argument("--png", help="plot both lines with the truss drawn above the axis")
    r.add_argument("--envelope", action="store_true",
                   help="add the extreme force of every rod under the unit moving load")
    r.add_argument("--samples", type=int, default=2,
                   help="sampled positions per segment, 2..50 (2: the path particles and the midpoints)")
    r.add_argument("--speed", type=float, metavar="V",
                   help="also run the load crossing at V m/s: the rod's force history against the "
                        "static line, and the dynamic amplification")
    r.add_argument("--speeds", metavar="V1,V2,…", help="several crossing speeds [m/s]: the "
                   "amplification against speed")
    from tools.cli_helpers import add_max_steps
    add_max_steps(r)
    r.set_defaults(func=cmd_influence)


def cmd_influence(args):
    from tools.check_cmd import check_output_folder
    from tools.cli_helpers import InputError, load
    if args.png and not args.png.lower().endswith(".png"):
        raise InputError(f"--png: expected a .png file name, got '{args.png}'")
    if not 2 <= args.samples <= 50:     # docs/files.md: at least the path particles and the midpoints
        raise InputError(f"--samples: expected 2..50, got {args.samples}")
    for p in (args.output, args.png):
        check_output_folder(p, InputError)
    speeds = parse_speeds(args, InputError)
    scene = load(args.scene)
    if speeds and getattr(scene, "beams", None) is not None:
        raise InputError("--speed: the moving-load crossing takes trusses only so far: this scene has beams")
    from engine.lessons.influence import InfluenceError, influence, public
    from engine.model.model import build_model
    model = build_model(scene)
    path = [s.strip() for s in args.path.split(",")] if args.path.strip() else []
    for k, s in enumerate(path):
        if not s:                      # "L0,,L1": a typo, not a path to guess at
            raise InputError(f"--path: item {k + 1} is empty in '{args.path}'")
    from tools.backend import init
    init("cpu")
    try:
        res = influence(model, args.rod, path, per_segment=args.samples, envelope=args.envelope,
                        progress=position_progress(f"fpm influence {os.path.basename(args.scene)}"),
                        quantity=args.quantity, end=args.end)
    except InfluenceError as e:
        raise InputError(str(e))
    runs = []
    if speeds:
        from engine.lessons.influence_speed import crossing
        r = model.rod_ids.index(args.rod)
        ids = {pid: i for i, pid in enumerate(model.particle_ids)}
        for v in speeds:
            try:
                runs.append(crossing(model, r, [ids[n] for n in path], v, scene.integrator,
                                     scene.precision, max_steps=args.max_steps))
            except ValueError as e:
                raise InputError(str(e))
        res["dynamic"] = [{"speed": c["speed"], "amplification": c["amplification"],
                           "static_peak": c["static_peak"], "status": c["status"],
                           "positions": [float(x) for x in c["position"]],
                           "values": [float(x) for x in c["dynamic"]]} for c in runs]
    from tools.cli_helpers import write_json
    write_json(args.output, public(res))
    if args.png:
        plot(model, res, args.png, runs)
    print(f"fpm influence: {what(model, res)}, {len(res['positions'])} positions; engine vs "
          f"{'the frame solve' if getattr(model, 'beams', None) is not None else 'direct stiffness'}: "
          f"largest difference {res['max_error_of_peak']:.2e} of the peak"
          + "".join(f"; at {c['speed']:g} m/s dynamic amplification {c['amplification']:.3f}" for c in runs),
          file=sys.stderr)
    return 0


def what(model, res):
    """The quantity in words: 'AC' (its axial force), 'the moment of AC at A', 'the shear of AC'."""
    q = res.get("quantity", "axial")
    if q == "axial":
        return res["rod"]
    if q == "shear":
        return f"the shear of {res['rod']}"
    r = model.rod_ids.index(res["rod"])
    at = model.particle_ids[model.rod_nodes[r, 0 if res["end"] == "start" else 1]]
    return f"the moment of {res['rod']} at {at}"


def axis_label(model, res):
    q = res.get("quantity", "axial")
    if q == "axial":
        return f"force in {res['rod']} per newton [N/N]\n(tension +)"
    if q == "shear":
        return f"shear of {res['rod']} per newton [N/N]\n((M_start + M_end)/L)"
    return (f"{what(model, res)}\nper newton [N m/N] (counter-clockwise\non the beam's end +)")


def parse_speeds(args, error):
    """The crossing speeds of --speed and --speeds [m/s], each finite and positive."""
    out = []
    if args.speed is not None:
        out.append(("--speed", args.speed))
    if args.speeds:
        for k, txt in enumerate(args.speeds.split(",")):
            try:
                out.append(("--speeds", float(txt)))
            except ValueError:
                raise error(f"--speeds: item {k + 1} is not a number: '{txt.strip()}'")
    for opt, v in out:
        if not (np.isfinite(v) and v > 0):
            raise error(f"{opt}: a speed must be a positive number of m/s, got {v:g}")
    return [v for _, v in out]


def position_progress(label, stream=None, clock=time.perf_counter):
    """`progress(done, total)` for the engine runs, on stderr: on a terminal a one-line bar (as
    tools.cli_helpers.progress_printer); piped, one line at every 10% of the positions once the run has
    taken over QUIET_SECONDS (a short run stays quiet). It changes nothing else."""
    stream = stream or sys.stderr
    start, shown = clock(), [0]
    tty = stream.isatty()

    def show(done, total):
        frac = done / total if total else 1.0
        if tty:
            n = int(frac * 30)
            stream.write(f"\r{label} [{'#' * n}{'.' * (30 - n)}] {frac * 100:5.1f}%  {done}/{total} positions")
            if done >= total:
                stream.write("\n")
        else:
            tenth = int(frac / STEP + 1e-9)
            if tenth <= shown[0] or clock() - start < QUIET_SECONDS:
                return
            shown[0] = tenth
            stream.write(f"{label}: {done}/{total} positions ({frac * 100:.0f}%)\n")
        stream.flush()
    return show


def plot(model, res, path, runs=()):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ids = model.particle_ids
    nodes = [ids.index(n) for n in res["path"]]
    pos = np.array(res["positions"])
    # along x when the path runs left to right (the truss above lines up with the axis)
    xs = model.x0[nodes, 0]
    along_x = bool(np.all(np.diff(xs) > 0))
    from engine.model.model import row_norm
    seg_len = row_norm(np.diff(model.x0[nodes], axis=0))
    up = model.x0.shape[1] - 1             # the truss drawn in elevation: x and y (z in 3D)
    start = np.concatenate([[0.0], np.cumsum(seg_len)])
    if along_x:
        horiz = np.interp(pos, start, xs)
        label = "x of the unit load [m]"
    else:
        horiz = pos
        label = "distance of the unit load along the path [m]"
    if runs:
        fig, axes = plt.subplots(3 if len(runs) > 1 else 2, 1, figsize=(8, 9.6 if len(runs) > 1 else 6.2),
                                 gridspec_kw={"height_ratios": [1, 1.6, 1.2][:3 if len(runs) > 1 else 2]})
        top, ax = axes[0], axes[1]
    else:
        fig, (top, ax) = plt.subplots(2, 1, figsize=(8, 6.2), sharex=along_x,
                                      gridspec_kw={"height_ratios": [1, 1.6]})
    r = model.rod_ids.index(res["rod"])
    for k, (a, b) in enumerate(model.rod_nodes):
        hot = k == r
        top.plot(model.x0[[a, b], 0], model.x0[[a, b], up], color="C3" if hot else "0.55",
                 lw=3.5 if hot else 1.6, zorder=3 if hot else 2)
    top.plot(model.x0[nodes, 0], model.x0[nodes, up], "o", color="k", ms=4, zorder=4)
    for i in np.flatnonzero(model.support.any(axis=1)):
        top.plot(model.x0[i, 0], model.x0[i, up], marker="^", color="g", ms=11, zorder=1)
    for i in nodes:
        top.annotate(ids[i], model.x0[i, [0, up]], textcoords="offset points", xytext=(0, -13), ha="center", fontsize=8)
    top.set_aspect("equal", adjustable="datalim")
    top.axis("off")
    import textwrap
    title = (f"{res['scene']}: influence line of {what(model, res)} (red) for a unit downward load on "
             + "-".join(res["path"]))
    top.set_title(textwrap.fill(title, 95, max_lines=3, placeholder=" …"), fontsize=10)  # long paths cut at the edge
    ax.axhline(0, color="k", lw=0.8)
    solver = "frame solve" if getattr(model, "beams", None) is not None else "direct stiffness"
    ax.plot(horiz, res["exact"], "-", color="C0", lw=2, label=f"{solver} (exact, linear)")
    if "values" in res:
        ax.plot(horiz, res["values"], "o", color="C1", ms=7, mfc="none", mew=2,
                label=f"FPM engine runs to equilibrium (max diff {res['max_error_of_peak']:.1e} of peak)")
    for k, c in enumerate(runs):       # the crossings: force per newton against the load's place
        inside = c["position"] <= c["length"]
        h = np.interp(c["position"], start, xs) if along_x else c["position"]
        ax.plot(np.where(inside, h, np.nan), c["dynamic"], "-", color=plt.get_cmap("plasma")(0.85 * k / max(1, len(runs) - 1)),
                lw=1.2, label=f"load at {c['speed']:g} m/s (dynamic amplification {c['amplification']:.3f})")
    ax.set_xlabel(label)
    ax.set_ylabel(axis_label(model, res))
    ax.grid(alpha=0.3)
    if runs or getattr(model, "beams", None) is not None:    # below the axis: the histories (a
        # beam's line peaks in every corner) fill the plot
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7.5)
    else:
        ax.legend(loc="best", fontsize=9)
    if len(runs) > 1:
        sx = axes[2]
        v = [c["speed"] for c in runs]
        sx.plot(v, [c["amplification"] for c in runs], "o-", color="C3")
        sx.axhline(1.0, color="k", lw=0.8)
        sx.set_xlabel("speed of the load [m/s]")
        sx.set_ylabel(f"dynamic amplification of {res['rod']}\nmax dynamic / max static")
        sx.grid(alpha=0.3)
    fig.tight_layout()
    from render.writer import save_png
    save_png(fig, path, dpi=100)
    plt.close(fig)
