"""`fpm accuracy` outputs: recommendation lines, observed orders, CSV, markdown, chart."""
from __future__ import annotations

import csv
import math
import os

from tools.accuracy.sweep import (BLOCK_REPEATS, BLOCK_SECONDS, INTEGRATORS, TIE, observed_order, recommend,
                                  recommendation_line)

COLUMNS = ("problem", "integrator", "precision", "dt_fraction", "dt", "steps", "simulated_s", "status",
           "wall_s", "wall_per_simulated_s", "step_s", "run_wall_s", "error")


def recommendations(rows, problems, target):
    out = []
    for p in problems:
        best = recommend(rows, target, p.key)
        line = recommendation_line(best, target, p.key)
        if best is None and _floor(rows, p.key) is not None:
            line += f" (the error stays near {_floor(rows, p.key):.2g} at every dt: a part dt does not reduce)"
        out.append(line)
    return out


def _floor(rows, key):
    errs = [r["error"] for r in rows if r["problem"] == key and r["precision"] == "f64" and math.isfinite(r["error"])]
    return min(errs) if errs else None


def orders(rows, problems):
    return {p.key: {i: observed_order(rows, p.key, i) for i in INTEGRATORS} for p in problems}


def markdown(rows, problems, target, took, workers):
    lines = ["# What accuracy costs in time", "",
             f"{len(rows)} runs in {took:.1f} s ({workers_text(workers)}). Wall time: the "
             f"run's steps × the time per step, the minimum over {BLOCK_REPEATS} timed blocks (≥ {BLOCK_SECONDS * 1e3:.0f} ms "
             "each) of the same "
             "engine on the same problem; start-up, kernel compilation and a warm-up run per configuration "
             "are excluded (`run_wall_s` in the CSV: one whole run, noisy). Error: "
             "largest |value − reference| / largest |reference|.", ""]
    for p in problems:
        lines.append(f"- **{p.key}** — {p.title}; reference: {p.reference_kind}; stable limit "
                     f"{p.limit:.3g} s ({getattr(p, 'limit_kind', 'stable limit')}).")
    lines += ["", "## Recommendation (cheapest setting with error ≤ "
              f"{target:g}; wall times within {100 * TIE:.0f}% of the cheapest count as a tie, the most "
              "accurate of them is named)", ""] + [f"- {line}" for line in recommendations(rows, problems, target)]
    lines += ["", "## Observed order (slope of log error over log dt, three smallest dt, f64)", "",
              "| problem | " + " | ".join(INTEGRATORS) + " |", "|---|" + "---|" * len(INTEGRATORS)]
    for key, o in orders(rows, problems).items():
        lines.append(f"| {key} | " + " | ".join("–" if not math.isfinite(v) else f"{v:.2f}" for v in o.values()) + " |")
    lines += ["", "Order 0: the error does not depend on dt (a run to rest, or a floor dt does not reduce).",
              "", "## All runs", "",
              "| problem | integrator | precision | dt [s] | dt / limit | steps | simulated [s] | wall [ms] | "
              "wall per simulated s [s] | error | status |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        err = "–" if not math.isfinite(r["error"]) else f"{r['error']:.2e}"
        lines.append(f"| {r['problem']} | {r['integrator']} | {r['precision']} | {r['dt']:.3g} | "
                     f"{r['dt_fraction']:g} | {r['steps']} | {r['simulated_s']:.3g} | {r['wall_s'] * 1e3:.3g} | "
                     f"{r['wall_per_simulated_s']:.3g} | {err} | {r['status']} |")
    return "\n".join(lines) + "\n"


def workers_text(workers):
    return "in one process" if workers <= 1 else f"{workers} worker processes side by side"


def write_outputs(rows, problems, folder, target, took, workers):
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "accuracy.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(folder, "accuracy.md"), "w") as fh:
        fh.write(markdown(rows, problems, target, took, workers))
    from tools.accuracy.chart import chart
    chart(rows, problems, os.path.join(folder, "accuracy.png"), target)
