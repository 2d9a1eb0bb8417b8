"""The printable pages of an exercise (see docs/exercises.md): one sheet page per problem (the
truss with its dimensions, supports and loads, and the questions with their units) and, after
grading, a summary page and one worked-solution page per rod asked. matplotlib's PDF backend
(DejaVu Sans, every glyph) writes the PDF with no date in it and the PNGs page by page: the same
problems give the same bytes."""
from __future__ import annotations

import io
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402

from engine.lessons.exercise import KN, question_text  # noqa: E402

A4 = (8.27, 11.69)          # inches
PDF_METADATA = {"CreationDate": None, "ModDate": None, "Creator": "FPM Studio (fpm exercise)"}
MONO = "DejaVu Sans Mono"
LOAD_COLOUR, SUPPORT_COLOUR, HOT, CUT = "#c0392b", "#2e7d32", "#c0392b", "#e67e22"


def _rc():
    return matplotlib.rc_context({"font.family": "DejaVu Sans", "pdf.fonttype": 42,
                                  "svg.hashsalt": "fpm", "path.simplify": False})


# ------------------------------------------------------------------------------- the drawing
def draw_truss(ax, model, loads, dims=True, hot=(), cut=(), part=None, point=None, joints=(),
               released=(), loads_on=True):
    """The truss in elevation: rods, labelled joints, supports, loads in kN and dimension chains.
    hot: rod indices drawn red; cut: rods cut by a section (dashed); part: particles of the part
    kept (the others drawn hollow); point: a moment point; joints: particles numbered in order."""
    x = model.x0
    ids = model.particle_ids
    span = float(np.ptp(x, axis=0).max()) or 1.0
    s = 0.045 * span                                   # symbol size
    for k, (a, b) in enumerate(model.rod_nodes):
        style = dict(color="0.15", lw=1.8, zorder=2)
        if k in cut:
            style = dict(color=CUT, lw=2.6, ls=(0, (4, 2)), zorder=3)
        if k in released:
            style = dict(color="0.6", lw=1.6, ls=(0, (1, 2)), zorder=2)
        if k in hot:
            style = dict(color=HOT, lw=3.4, zorder=4)
        ax.plot(x[[a, b], 0], x[[a, b], 1], solid_capstyle="round", **style)
    keep = set(range(model.n_particles)) if part is None else set(part)
    joined = set(np.unique(model.rod_nodes)) | set(np.flatnonzero(model.support.any(axis=1)))
    cx, cy = x[:, 0].mean(), x[:, 1].mean()
    sup = np.flatnonzero(model.support.any(axis=1))
    wall = len(sup) > 1 and np.ptp(x[sup, 0]) < 1e-9 and np.ptp(x[:, 0]) > 0   # supports one above the other
    for i in sorted(joined):
        ax.plot(*x[i], "o", ms=6, mfc="0.1" if i in keep else "white", mec="0.1", zorder=5)
        d = x[i] - (cx, cy)
        off = np.array([np.sign(d[0]) * 0.5 + 0.001, 0.9 if d[1] >= 0 else -1.3]) * s
        if loads[i, 1] != 0:             # beside its load's arrow, not on it
            off[0] = 1.0 * s
        if model.support[i].any():       # beside its support, not under it
            off = np.array([(1.0 if d[0] >= 0 else -1.0) * 1.9, 0.55]) * s
            if wall:
                off = np.array([0.9 if d[0] <= 0 else -0.9, 0.9 if d[1] >= 0 else -0.9]) * s
        ax.text(x[i, 0] + off[0], x[i, 1] + off[1], ids[i], ha="center", va="center", fontsize=9,
                zorder=6, bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
    reach = [x[i] for i in joined]
    for i in sup:
        side = (-1.0 if x[i, 0] <= cx else 1.0, 0.0) if wall else None
        _support(ax, x[i], model.support[i], s, side)
        reach += [x[i] - 2.8 * s, x[i] + (0, -2.8 * s)]
    if loads_on:
        for i in np.flatnonzero(np.any(loads != 0, axis=1)):
            reach += _load(ax, x[i], loads[i], s, (cx, cy))
    if point is not None:
        ax.plot(*point, marker="*", ms=16, color="#1565c0", zorder=7)
        ax.annotate("moment point", point, textcoords="offset points", xytext=(8, 8), fontsize=8,
                    color="#1565c0", zorder=7)
    for n, j in enumerate(joints, 1):
        ax.plot(*x[j], "o", ms=17, mfc="none", mec="#1565c0", mew=1.6, zorder=6)
        ax.annotate(str(n), x[j], textcoords="offset points", xytext=(-12, 6), fontsize=9,
                    color="#1565c0", weight="bold", zorder=7)
    reach = np.array(reach)
    lo, hi = reach.min(axis=0), reach.max(axis=0)
    if dims:
        _dimensions(ax, x[sorted(joined)], s, lo)
        lo = lo - (3.5 * s, 3.0 * s)
    ax.set_xlim(lo[0] - s, hi[0] + s)
    ax.set_ylim(lo[1] - s, hi[1] + s)
    ax.set_aspect("equal")
    ax.axis("off")


def _support(ax, p, sup, s, side=None):
    """A pin (both components): a triangle on hatched ground (below, or beside for a wall); a
    roller (one component): the triangle on two wheels, set against the direction it restrains."""
    along = side if side is not None and sup.all() else (0.0, -1.0) if sup[1] else (-1.0, 0.0)
    d = np.array(along)
    t = np.array([-d[1], d[0]])
    base = p + 1.6 * s * d
    tri = np.array([p, base + 0.9 * s * t, base - 0.9 * s * t, p])
    ax.fill(tri[:, 0], tri[:, 1], fc="white", ec=SUPPORT_COLOUR, lw=1.5, zorder=1)
    ground = base
    if not sup.all():
        for w in (-0.5, 0.5):
            c = base + w * s * t + 0.35 * s * d
            ax.add_patch(plt.Circle(c, 0.3 * s, fc="white", ec=SUPPORT_COLOUR, lw=1.2, zorder=1))
        ground = base + 0.7 * s * d
    g0, g1 = ground + 1.3 * s * t, ground - 1.3 * s * t
    ax.plot([g0[0], g1[0]], [g0[1], g1[1]], color=SUPPORT_COLOUR, lw=1.5, zorder=1)
    for k in np.linspace(-1.1, 1.1, 6):
        a = ground + k * s * t
        b = a + 0.45 * s * (d - t)
        ax.plot([a[0], b[0]], [a[1], b[1]], color=SUPPORT_COLOUR, lw=0.9, zorder=1)


def _load(ax, p, F, s, centre):
    """An arrow for each non-zero component, labelled in kN, on the outside of the truss: it
    pushes on the joint from outside, or pulls it outwards (a deck load below the bottom chord).
    Returns the points the drawing reaches (for the dimension chains)."""
    reach = []
    for c in range(2):
        if F[c] == 0:
            continue
        d = np.zeros(2)
        d[c] = np.sign(F[c])
        out = p[c] - centre[c]
        push = -d[c] * out > 1e-9 or abs(out) <= 1e-9
        L = 3.2 * s
        head, tail = (p - 0.25 * s * d, p - L * d) if push else (p + L * d, p + 0.25 * s * d)
        ax.annotate("", head, tail, arrowprops=dict(arrowstyle="-|>", color=LOAD_COLOUR, lw=1.8,
                                                    mutation_scale=14), zorder=6)
        end = tail - 0.4 * s * d if push else head + 0.4 * s * d
        away = end - p
        ax.text(end[0], end[1], f"{abs(F[c]) / KN:g} kN", color=LOAD_COLOUR, fontsize=9,
                ha="center" if c == 1 else ("left" if away[0] > 0 else "right"),
                va=("bottom" if away[1] > 0 else "top") if c == 1 else "center", zorder=6)
        reach.append(end + (np.array([0.0, 1.2 * s * np.sign(away[1])]) if c == 1 else
                            np.array([3.0 * s * np.sign(away[0]), 0.0])))
    return reach


def _dimensions(ax, x, s, low):
    """Chains of dimensions: below the truss between the joints' distinct x, on the left between
    their distinct y (whole metres shown without decimals)."""
    xs = np.unique(np.round(x[:, 0], 6))
    ys = np.unique(np.round(x[:, 1], 6))
    y0 = low[1] - 1.5 * s
    x0 = low[0] - 1.5 * s
    kw = dict(color="0.35", lw=0.8)
    if len(xs) > 1:
        ax.plot([xs[0], xs[-1]], [y0, y0], **kw)
        for v in xs:
            ax.plot([v, v], [y0 - 0.4 * s, y0 + 0.4 * s], **kw)
        for a, b in zip(xs, xs[1:]):
            ax.text((a + b) / 2, y0 - 0.35 * s, f"{b - a:g} m", ha="center", va="top", fontsize=8, color="0.25")
    if len(ys) > 1:
        ax.plot([x0, x0], [ys[0], ys[-1]], **kw)
        for v in ys:
            ax.plot([x0 - 0.4 * s, x0 + 0.4 * s], [v, v], **kw)
        for a, b in zip(ys, ys[1:]):
            ax.text(x0 - 0.4 * s, (a + b) / 2, f"{b - a:g} m", ha="right", va="center", fontsize=8,
                    color="0.25", rotation=90)


# ---------------------------------------------------------------------------------- the pages
def _facts(model):
    """One line: stiffness, yield limits, what is neglected."""
    EA = model.EA
    words = [f"EA = {_sci(EA[0])} N for every rod" if np.allclose(EA, EA[0]) else "EA as listed in the scene"]
    yt, yc = model.yield_tension, model.yield_compression
    if np.isfinite(yt).any() or np.isfinite(yc).any():
        groups = {}
        for k, lim in enumerate(zip(yt, yc)):
            groups.setdefault(lim, []).append(model.rod_ids[k])
        def lim_words(t, c):
            return (f"{t / KN:g} kN" if t == c else f"{t / KN:g} kN in tension, {c / KN:g} kN in compression") \
                if np.isfinite(t) and np.isfinite(c) else "none (elastic)"
        order = sorted(groups.items(), key=lambda g: len(g[1]))
        if len(order) == 1:
            words.append(f"yield force {lim_words(*order[0][0])} in every rod (elastic–perfectly plastic)")
        elif len(order) == 2 and len(order[0][1]) <= 6:
            (small, rods), (big, _) = order
            names = ", ".join(rods[:-1]) + " and " + rods[-1] if len(rods) > 1 else rods[0]
            words.append(f"yield force {lim_words(*small)} in {names}, {lim_words(*big)} in "
                         "every other rod (elastic–perfectly plastic)")
        else:
            words.append("yield forces as in the scene file")
    words.append("self-weight neglected; forces in kN, tension positive")
    return "; ".join(words) + "."


def _sci(v):
    """2.0·10⁹ for 2e9."""
    m, e = f"{v:.2e}".split("e")
    sup = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return f"{float(m):g}·10{str(int(e)).translate(sup)}" if int(e) not in (0, 1, 2) else f"{v:g}"


def sheet_figure(pid, title, model, loads, questions):
    fig = plt.figure(figsize=A4)
    fig.text(0.07, 0.955, f"Problem {pid}: {title}", fontsize=16, weight="bold")
    fig.text(0.07, 0.93, textwrap.fill(_facts(model), 105), fontsize=9, va="top", color="0.25")
    n = len(questions)
    top = 0.52 if n <= 14 else 0.6
    ax = fig.add_axes([0.06, top, 0.88, 0.88 - top])
    draw_truss(ax, model, loads)
    fs = 11 if n <= 14 else 9.5
    step = min(0.034, (top - 0.08) / max(n, 1))
    y = top - 0.035
    fig.text(0.07, y, "Questions (write the answers in answers-template.yaml)", fontsize=12, weight="bold")
    for q in questions:
        y -= step
        unit = "" if q["unit"] == "-" else f"   [{q['unit']}]"
        text = question_text(q).replace(f" [{q['unit']}]", "")
        fig.text(0.08, y, f"{q['id']}.", fontsize=fs, weight="bold")
        fig.text(0.14, y, textwrap.shorten(text, 84, placeholder=" …") + unit, fontsize=fs)
        fig.text(0.845, y, "__________", fontsize=fs, color="0.55")
    return fig


def summary_figure(grade, titles):
    fig = plt.figure(figsize=A4)
    fig.text(0.07, 0.955, f"Grade: {grade['score']} of {grade['total']}", fontsize=16, weight="bold")
    y = 0.92
    lines = []
    for pid, qs in grade["problems"].items():
        lines.append((f"{pid}: {titles.get(pid, '')}", True))
        for qid, g in qs.items():
            mark = "✓" if g["correct"] else "✗"
            exp = g["expected"]
            exp = " or ".join(exp) if isinstance(exp, list) else _val(exp)
            head = f"  {mark} {qid}: given {_val(g['given'])}, expected {exp}"
            lines.append((head, False))
            for part in textwrap.wrap(g["feedback"], 92):
                lines.append(("      " + part, False))
    step = min(0.02, 0.86 / max(len(lines), 1))
    fs = 9.5 if step >= 0.018 else 7.5
    for text, bold in lines:
        fig.text(0.07, y, text, fontsize=fs, family=MONO, weight="bold" if bold else "normal",
                 color="0.1" if bold or "✓" in text[:4] else ("#b71c1c" if "✗" in text[:4] else "0.3"))
        y -= step
    return fig


def _val(v):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).lower() if isinstance(v, bool) else str(v)


def solution_figure(pid, q, model, loads, worked, grade_row=None):
    fig = plt.figure(figsize=A4)
    how = {"sections": "method of sections", "joints": "method of joints",
           "force method": "force method", "stiffness": "direct stiffness"}[worked.method]
    fig.text(0.07, 0.955, f"{pid} {q['id']}: force in {worked.rod} — {how}", fontsize=15, weight="bold")
    if grade_row is not None:
        mark = "right" if grade_row["correct"] else "wrong"
        fig.text(0.07, 0.93, f"Your answer: {_val(grade_row['given'])} kN ({mark}). "
                 + textwrap.shorten(grade_row["feedback"], 110, placeholder=" …"), fontsize=9,
                 va="top", color="#1b5e20" if grade_row["correct"] else "#b71c1c")
    lines = []
    for ln in worked.lines:
        lines += textwrap.wrap(ln, 96, subsequent_indent="      ") or [""]
    top = 0.6 if len(lines) <= 26 else 0.66
    ax = fig.add_axes([0.06, top, 0.88, 0.9 - top])
    r = model.rod_ids.index(worked.rod)
    draw_truss(ax, model, loads, dims=True, hot=(r,), cut=worked.cut, part=worked.part or None,
               point=worked.point, joints=worked.joints, released=worked.released)
    step = min(0.021, (top - 0.05) / max(len(lines), 1))
    fs = 9 if step >= 0.018 else 7.5
    y = top - 0.03
    for ln in lines:
        fig.text(0.07, y, ln, fontsize=fs, family=MONO)
        y -= step
    return fig


# ---------------------------------------------------------------------------------- the files
def pdf_bytes(figures) -> bytes:
    buf = io.BytesIO()
    with _rc(), PdfPages(buf, metadata=PDF_METADATA) as pdf:
        for fig in figures:
            pdf.savefig(fig)
    return buf.getvalue()


def png_bytes(fig, dpi=100) -> bytes:
    buf = io.BytesIO()
    with _rc():
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def render_pages(make_figures, dpi=100):
    """(pdf bytes, [png bytes per page]) of the figures `make_figures()` returns (all made and
    closed here, inside the same font settings)."""
    with _rc():
        figs = make_figures()
        try:
            pdf = pdf_bytes(figs)
            pngs = [png_bytes(f, dpi) for f in figs]
        finally:
            for f in figs:
                plt.close(f)
    return pdf, pngs
