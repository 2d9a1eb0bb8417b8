"""The `fpm accuracy` chart: error against wall time, one panel per problem.

Colour = integrator, solid line and filled circle = f64, dashed line and open square = f32;
the dt of each f64 point is written beside it (the f32 point of the same dt sits at about the
same wall time); a ring marks the runs nearest the stable limit, a star the recommendation,
a cross at the top a run that blew up.
"""
from __future__ import annotations

import math
import textwrap

from tools.accuracy.sweep import INTEGRATORS, recommend

DPI = 90
COLOURS = {"verlet": "#1f77b4", "euler": "#ff7f0e", "taylor2": "#d62728"}
STYLE = {"f64": dict(ls="-", marker="o", mfc=None), "f32": dict(ls="--", marker="s", mfc="white")}


def _series(rows, key, integ, prec):
    return sorted((r for r in rows if r["problem"] == key and r["integrator"] == integ
                   and r["precision"] == prec), key=lambda r: -r["dt"])


def roundoff_grows(rows, key):
    """True when an f32 error grows as dt shrinks (more steps) while the f64 one does not."""
    for integ in INTEGRATORS:
        s32 = [r["error"] for r in _series(rows, key, integ, "f32") if math.isfinite(r["error"])]
        s64 = [r["error"] for r in _series(rows, key, integ, "f64") if math.isfinite(r["error"])]
        if len(s32) >= 2 and len(s64) >= 2 and s32[-1] > 1.5 * min(s32) and s32[-1] > 3 * s64[-1]:
            return True
    return False


def chart(rows, problems, path, target):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    n = len(problems)
    cols = 1 if n == 1 else 2
    nrow = math.ceil(n / cols)
    size = (11.0, 7.4) if n == 1 else (7.4 * cols, 5.6 * nrow + 0.6)
    fig, axes = plt.subplots(nrow, cols, figsize=size, squeeze=False, dpi=DPI)
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax, p in zip(axes.flat, problems):
        mine = [r for r in rows if r["problem"] == p.key]
        finite = [r["error"] for r in mine if math.isfinite(r["error"]) and r["error"] > 0]
        lo = min(finite + [target]) / 3
        hi = min(max(finite + [target]) * 3, 10.0)
        top = hi
        left = min((r["wall_s"] * 1e3 for r in mine if r["wall_s"] > 0), default=1e-3)
        labels = []
        for integ in INTEGRATORS:
            for prec in ("f64", "f32"):
                s = _series(rows, p.key, integ, prec)
                st = STYLE[prec]
                ok = [r for r in s if math.isfinite(r["error"]) and r["error"] > 0]
                ax.plot([r["wall_s"] * 1e3 for r in ok], [min(r["error"], top) for r in ok], st["ls"],
                        marker=st["marker"], color=COLOURS[integ], mfc=st["mfc"] or COLOURS[integ], ms=6, lw=1.6)
                bad = [r for r in s if not (math.isfinite(r["error"]) and r["error"] <= top)]
                if bad:      # a run that blew up at its first check took no timed steps: drawn at the left edge
                    ax.plot([max(r["wall_s"] * 1e3, left) for r in bad], [top] * len(bad), "x", color=COLOURS[integ],
                            ms=9, mew=2, clip_on=False)
                if prec == "f64":
                    labels += [(r, integ) for r in ok if r["error"] <= top]
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(lo, top * 1.05)
        _label_points(fig, ax, labels)
        near = [r for r in mine if r["dt_fraction"] == max(p.fracs) and math.isfinite(r["error"])
                and r["error"] <= top]
        ax.plot([r["wall_s"] * 1e3 for r in near], [r["error"] for r in near], "o", ms=14, mfc="none",
                mec="0.3", mew=1.2)
        best = recommend(rows, target, p.key)
        if best is not None:
            ax.plot([best["wall_s"] * 1e3], [best["error"]], "*", ms=20, mfc="gold", mec="k", zorder=5)
        ax.axhline(target, color="0.4", ls=":", lw=1)
        ax.text(0.005, target, f"target {target:g}", transform=ax.get_yaxis_transform(), ha="left",
                va="bottom", fontsize=8, color="0.3")
        ax.set_xlabel("wall time of the steps [ms]")
        ax.set_ylabel(p.quantity)
        ax.set_title(p.title, fontsize=11, fontweight="bold")
        ax.grid(True, which="major", alpha=0.35)
        ax.grid(True, which="minor", alpha=0.1)
        notes = [p.note] if p.note else []
        if roundoff_grows(rows, p.key):
            notes.append("f32 (dashed): the error grows with more steps: each step's round-off "
                         "(7 digits) adds up")
        notes.append("reference: " + p.reference_kind)
        notes.append(f"{getattr(p, 'limit_kind', 'stable limit')}: dt = {p.limit:.2g} s "
                     f"(ringed: {max(p.fracs):g} × that)")
        width = 130 if n == 1 else 78
        notes = [textwrap.fill(t, width) if "\n" not in t else t for t in notes]
        ax.text(0.0, -0.16 if n > 1 else -0.12, "\n".join(notes), transform=ax.transAxes, fontsize=8.5, va="top", ha="left",
                color="0.15")
    handles = [Line2D([], [], color=COLOURS[i], lw=2.5, label=i) for i in INTEGRATORS]
    handles += [Line2D([], [], color="0.3", ls="-", marker="o", label="f64"),
                Line2D([], [], color="0.3", ls="--", marker="s", mfc="white", label="f32"),
                Line2D([], [], ls="", marker="o", ms=12, mfc="none", mec="0.3", label=f"dt = {max(problems[0].fracs):g} × stable limit"),
                Line2D([], [], ls="", marker="*", ms=14, mfc="gold", mec="k", label="cheapest meeting the target"),
                Line2D([], [], ls="", marker="x", ms=8, mew=2, color="0.3", label="blew up (drawn at the top)")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles) if n > 1 else 4, fontsize=9,
               frameon=False)
    h = size[1]
    fig.suptitle("What accuracy costs in time: lower is more accurate, left is faster "
                 "(numbers at the points: dt in s)", fontsize=13 if n > 1 else 12, y=1 - 0.08 / h, va="top")
    fig.text(0.5, 1 - 0.36 / h, "wall time = steps × time per step (the fastest of 7 short timed blocks); start-up and "
             "compilation not counted", ha="center", va="top", fontsize=9, color="0.3")
    fig.tight_layout(rect=(0, 0.04 if n > 1 else 0.09, 1, 1 - 0.6 / h), h_pad=4.0)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _label_points(fig, ax, labels):
    """Write dt beside each point, skipping a label that would overlap one already written
    (points of the same dt for other integrators carry the same number)."""
    ax.autoscale_view()       # final limits: data → points without drawing the figure
    placed = []
    for r, integ in labels:
        x, y = ax.transData.transform((r["wall_s"] * 1e3, r["error"])) * 72.0 / fig.dpi   # points
        for dx, dy in ((4, 4), (4, -11), (-40, 4), (-40, -11)):
            box = (x + dx, y + dy, x + dx + 36, y + dy + 9)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed):
                placed.append(box)
                ax.annotate(f"{r['dt']:.1e}", (r["wall_s"] * 1e3, r["error"]), xytext=(dx, dy),
                            textcoords="offset points", fontsize=7, color=COLOURS[integ])
                break
