"""`fpm lesson SCENE --remove ROD [--at T] [-o DIR]`: sudden member loss (docs/dynamics.md).

The scene runs with one event, the rod removed at T (the scene's own events are replaced by it);
every rod's force is recorded on a fixed grid of steps; DIR/member_loss.json holds, per rod, the
static force before the loss and after it (exact, linear: engine/analysis/statics.py), the peak of the
run and the amplification (peak − before)/(after_static − before); DIR/member_loss.png draws the
histories with those lines, and the amplifications against the undamped 2.0 and the SDOF
estimate for the scene's damping (engine/lessons/member_loss.py).
"""
import math
import os
import sys

import numpy as np

SAMPLES = 4_000      # force samples over the run at most (every k-th step, k from the scene)


def cmd_member_loss(args):
    from tools.cli_helpers import InputError, load, progress_printer
    scene = load(args.scene)
    from engine.model.model import build_model
    model = build_model(scene)
    name = os.path.basename(args.scene)
    if args.remove not in model.rod_ids:
        raise InputError(f"--remove: no rod '{args.remove}' in {name}")
    r = model.rod_ids.index(args.remove)
    at = args.at
    if at is None:
        own = [t for t, k in model.events if k == r]
        at = own[0] if own else 0.5 * scene.duration
    if not (math.isfinite(at) and 0.0 <= at < scene.duration):
        raise InputError(f"--at: the loss must happen during the run (0 ≤ T < {scene.duration:g} s, "
                         f"the scene's duration), got {at:g}")
    model = model.with_changes(events=((float(at), r),))
    from engine.run.runner import settings_for
    st = settings_for(scene, model, max_steps=args.max_steps)
    for w in st.warnings:
        print(f"fpm: warning: {w}", file=sys.stderr)
    late = model.with_changes(events=()).settle_time
    if late > at:
        print(f"fpm: warning: the loads still change after the loss (until t = {late:.4g} s); the "
              f"static forces are those of the loads at t = {at:g} s", file=sys.stderr)
    from tools.backend import init
    init("cpu")
    res = run_member_loss(model, st, args.remove, at, progress=progress_printer(f"fpm lesson {name}"))
    doc, info, out = res["doc"], res["info"], res["outcome"]
    times, forces = res["times"], res["forces"]
    fig = figure(scene.name, model, doc, info, times, forces, out)
    os.makedirs(args.output, exist_ok=True)
    png = os.path.join(args.output, "member_loss.png")
    js = os.path.join(args.output, "member_loss.json")
    from render.writer import save_png
    from tools.cli_helpers import write_json
    import matplotlib.pyplot as plt
    save_png(fig, png, dpi=100)
    plt.close(fig)
    write_json(js, doc)
    print("fpm lesson: " + summary_line(doc, info) + f"; run: {out.status} at t = {out.time:.4g} s"
          + f" → {js}, {png}", file=sys.stderr)
    return 3 if out.status == "diverged" else 0


def run_member_loss(model, st, rod, at, progress=None, samples=SAMPLES) -> dict:
    """Run `model` (its one event: `rod` removed at `at`) under the settings, recording every
    rod's force every k-th step (at most `samples` samples); returns the lesson's numbers
    (`doc`, `info`: engine.lessons.member_loss.member_loss), `times` (K,), `forces` (K, R) and the
    run's `outcome`."""
    from engine.lessons.member_loss import member_loss
    from engine.run.runner import make_simulation, run
    total = max(1, math.ceil(st.duration / st.dt * (1 - 1e-12)))
    every = max(1, -(-total // samples))
    # the forces as history rows (a row stops the steps but checks nothing: cheaper than frames)
    probes = [{"kind": "rod", "index": j, "id": rid, "quantity": "force"} for j, rid in enumerate(model.rod_ids)]
    out = run(make_simulation(model, st), st, probes=probes, history_every=every, progress=progress)
    hist = np.array(out.history).reshape(-1, model.n_rods + 1)
    times, forces = hist[:, 0], hist[:, 1:]
    doc, info = member_loss(model, rod, at, times, forces)
    return {"doc": doc, "info": info, "times": times, "forces": forces, "outcome": out}


def summary_line(doc, info):
    """'U2L3 removed at t = 2 s: largest amplification 1.86 (U2U3); SDOF estimate 1.89 for
    ζ = 0.037, undamped 2.0'."""
    amps = {k: doc["rods"][k]["amplification"] for k in main_rods(doc)}
    head = f"{doc['rod']} removed at t = {doc['at']:g} s"
    if info["mechanism"]:
        return head + ": without it the structure is a mechanism (no static state after the loss)"
    text = head
    if amps:
        top = max(amps, key=lambda k: abs(amps[k] - 1.0))
        text += f": largest amplification {amps[top]:.3g} ({top})"
    if info["sdof_estimate"] is not None:
        text += f"; SDOF estimate {info['sdof_estimate']:.3g} for ζ = {info['zeta']:.3g}, undamped 2.0"
    return text


MAIN = 0.2       # rods whose static force changes by at least this fraction of the largest change


def main_rods(doc):
    """The rods (not the removed one) whose static force changes by at least MAIN of the
    largest change: the ones the loss loads (drawn in colour, named in the summary)."""
    rows = {k: v for k, v in doc["rods"].items() if v["amplification"] is not None and k != doc["rod"]}
    big = max((abs(v["after_static"] - v["before"]) for v in rows.values()), default=0.0)
    return [k for k, v in rows.items() if abs(v["after_static"] - v["before"]) >= MAIN * big]


def figure(title, model, doc, info, times, forces, out):
    """Top: every rod's force against time — the rods the loss loads in colour, with their static
    force before (left of the loss) and after it (right) dashed and their peak as a dot; the
    others thin and grey. Bottom: the amplification of every rod whose force changes, with the
    undamped 2.0 and the SDOF estimate."""
    import textwrap

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    at = doc["at"]
    fig, (ax, zx, bx) = plt.subplots(3, 1, figsize=(9.5, 11.5), gridspec_kw={"height_ratios": [1.4, 1.1, 1]})
    t_end = float(times[-1]) if len(times) else at
    big = float(np.abs(forces).max()) if forces.size else 0.0
    unit, scale = ("kN", 1e3) if big >= 1e3 else ("N", 1.0)
    main = main_rods(doc)
    colour = {rid: plt.get_cmap("tab10")(q % 10) for q, rid in enumerate(main)}
    t0 = times[0] if len(times) else 0.0
    for axis in (ax,):
        for j, rid in enumerate(model.rod_ids):
            row = doc["rods"][rid]
            label = axis is ax
            if rid == doc["rod"]:
                axis.plot(times, forces[:, j] / scale, color="k", lw=2.0, label=f"{rid} (removed)" if label else None)
                axis.plot([t0, at], [row["before"] / scale] * 2, ":", color="k", lw=1.0)
                continue
            if rid not in colour:
                first = j == min(k for k, r in enumerate(model.rod_ids) if r not in colour and r != doc["rod"])
                axis.plot(times, forces[:, j] / scale, color="0.7", lw=0.7, zorder=1,
                          label="other rods" if label and first else None)
                continue
            c = colour[rid]
            axis.plot(times, forces[:, j] / scale, color=c, lw=1.4, label=rid if label else None, zorder=3)
            axis.plot([t0, at], [row["before"] / scale] * 2, "--", color=c, lw=1.0, zorder=4)
            axis.plot([at, t_end], [row["after_static"] / scale] * 2, "--", color=c, lw=1.0, zorder=4)
            k = np.flatnonzero(times >= at)
            if len(k):
                kk = k[int(np.argmin(np.abs(forces[k, j] - row["peak"])))]
                axis.plot([times[kk]], [row["peak"] / scale], "o", color=c, ms=5, mec="k", mew=0.6, zorder=5)
        axis.axvline(at, color="k", lw=0.8)
        axis.grid(alpha=0.3)
    # the moment of the loss, normalised: (F − before)/(after − before) of the coloured rods goes
    # from 0 past 1 (the new static force) towards 2 (undamped), from two periods of the dominant
    # mode before the loss to ten after
    period = 2 * np.pi / info["omega"] if info.get("omega") else 0.02 * max(t_end - t0, 1e-9)
    lo, hi = max(t0, at - 2 * period), min(t_end, at + 10 * period)
    inside = (times >= lo) & (times <= hi)
    for rid in main:
        j, row = model.rod_ids.index(rid), doc["rods"][rid]
        y = (forces[inside, j] - row["before"]) / (row["after_static"] - row["before"])
        zx.plot(times[inside], y, color=colour[rid], lw=1.4, label=rid)
    for level, style, words in ((0.0, ("0.5", "-", 0.8), "before"), (1.0, ("0.3", "-", 1.0), "static after"),
                                (2.0, ("k", "--", 1.2), "undamped 2.0")):
        zx.axhline(level, color=style[0], ls=style[1], lw=style[2])
        zx.annotate(words, (1.0, level), xycoords=("axes fraction", "data"), xytext=(3, 0),
                    textcoords="offset points", va="center", fontsize=8)
    if info["sdof_estimate"] is not None:
        zx.axhline(info["sdof_estimate"], color="C3", ls="-.", lw=1.2)
    zx.axvline(at, color="k", lw=0.8)
    zx.set_xlim(lo, hi)
    zx.grid(alpha=0.3)
    zx.set_xlabel("time [s]")
    zx.set_ylabel("(F − before) / (after − before)")
    zx.set_title("the moment of the loss, each coloured rod's force scaled to its static change "
                 "(dash-dot: the SDOF estimate)", fontsize=9)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"rod force [{unit}] (tension +)")
    head = (f"{title}: sudden loss of {doc['rod']}. Coloured: the rods whose static force changes "
            "most; dashed: static before / after (exact, linear); dots: peaks")
    ax.set_title(textwrap.fill(head, 100), fontsize=9.5)
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    rows = [(k, v) for k, v in doc["rods"].items() if v["amplification"] is not None and k != doc["rod"]]
    if rows:
        ids = [k for k, _ in rows]
        amps = [v["amplification"] for _, v in rows]
        for q, (rid, a) in enumerate(zip(ids, amps)):
            bx.bar(q, a, color=colour.get(rid, "0.8"))
            if a > 4.0:
                bx.annotate(f"{a:.1f}", (q, 4.0), ha="center", va="top", fontsize=7, xytext=(0, -2),
                            textcoords="offset points")
        bx.set_xticks(range(len(ids)))
        bx.set_xticklabels(ids, rotation=60 if len(ids) > 8 else 0, fontsize=8)
        bx.axhline(2.0, color="k", ls="--", lw=1.2, label="undamped: 2.0")
        if info["sdof_estimate"] is not None:
            bx.axhline(info["sdof_estimate"], color="C3", ls="-.", lw=1.2,
                       label=f"SDOF 1 + exp(−πζ/√(1−ζ²))\n= {info['sdof_estimate']:.3f} (ζ = {info['zeta']:.3g})")
        bx.axhline(1.0, color="0.5", lw=0.8, label="static: 1.0")
        bx.set_ylim(min(0.0, min(amps) - 0.1), min(max(2.2, max(amps) + 0.1), 4.0))
        bx.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    else:
        bx.text(0.5, 0.5, "without the rod the structure is a mechanism: no static state after the loss"
                if info["mechanism"] else "no rod's force changes", ha="center", va="center",
                transform=bx.transAxes)
    bx.set_ylabel("amplification\n(peak − before) / (after − before)")
    bx.grid(alpha=0.3, axis="y")
    bx.set_title(f"run: {out.status} at t = {out.time:.3g} s; grey bars: rods whose force changes by "
                 f"under {MAIN:.0%} of the largest change (a small change's ratio)", fontsize=9)
    fig.tight_layout()
    return fig
