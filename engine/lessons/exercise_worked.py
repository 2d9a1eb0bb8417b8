"""Worked solutions of rod forces, the way a student would find them by hand (see
docs/exercises.md): the method of sections (a cut whose other rods meet in one point, or are
parallel), the method of joints (a chain of joints with at most two unknowns each, from the
reactions on), or, for a truss indeterminate to degree 1, the force method. Every number comes
from the equations written; each result is checked against the direct-stiffness solution.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from engine.analysis import statics
from engine.lessons.exercise import KN

MAX_CUT = 3          # other rods cut by a section besides the asked one


@dataclass
class Worked:
    rod: str
    method: str                   # "sections" | "joints" | "force method" | "stiffness"
    value: float                  # [N], tension positive (from the equations)
    lines: list                   # the text, one equation or sentence a line
    cut: list = field(default_factory=list)      # rod indices cut by the section
    part: list = field(default_factory=list)     # particle indices of the part kept
    point: tuple | None = None                   # the moment point (x, y) [m]
    joints: list = field(default_factory=list)   # particle indices in the order solved
    released: list = field(default_factory=list)  # rod indices released (force method)


def _f(v):
    """A number for the page: 2 decimals, no negative zero."""
    v = 0.0 if abs(v) < 5e-13 else v
    return f"{v:.2f}"


def _kn(v):
    return f"{_f(v / KN)} kN"


def _state(N):
    if abs(N) < 1e-9 * KN:
        return "zero force"
    return "tension" if N > 0 else "compression"


# ----------------------------------------------------------------------------------- reactions
def reactions_known(model):
    """Whether the reactions follow from the equilibrium of the whole truss (three restraints)."""
    return int(model.support.sum()) == 3


def reaction_lines(sol):
    m = sol.model
    sup = [i for i in range(m.n_particles) if m.support[i].any()]
    R = sol.reaction
    vals = ", ".join(f"{m.particle_ids[i]}.{'xy'[c]} = {_kn(R[i, c])}" for i in sup for c in range(2)
                     if m.support[i, c])
    out = []
    pins = [i for i in sup if m.support[i].all()]
    rollers = [i for i in sup if m.support[i].sum() == 1]
    if reactions_known(m) and len(pins) == 1 and len(rollers) == 1:
        a, b = pins[0], rollers[0]
        c = int(np.flatnonzero(m.support[b])[0])
        terms, total = [], 0.0
        for i in np.flatnonzero(np.any(sol.loads != 0, axis=1)):
            dx, dy = m.x0[i] - m.x0[a]
            for comp, arm in ((sol.loads[i, 1], dx), (sol.loads[i, 0], -dy)):
                if abs(comp) > 0 and abs(arm) > 1e-12:
                    terms.append(f"({_f(comp / KN)})({_f(arm)})")
                    total += comp * arm
        d = m.x0[b] - m.x0[a]
        arm = d[0] if c == 1 else -d[1]
        pa, pb = m.particle_ids[a], m.particle_ids[b]
        out.append(f"Whole truss, moments about {pa} (anticlockwise +; kN, m): "
                   f"{' + '.join(terms) or '0'} + {pb}.{'xy'[c]}·({_f(arm)}) = 0")
        out.append(f"   → {pb}.{'xy'[c]} = {_f(-total / arm / KN)} kN; then ΣFx = 0 and ΣFy = 0 give the rest.")
    out.append(f"Reactions: {vals}.")
    return out


# ---------------------------------------------------------------------------- method of sections
def _parts(model, removed):
    """Connected parts of the truss without the `removed` rods: (N,) part label."""
    n = model.n_particles
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    for k, (a, b) in enumerate(model.rod_nodes):
        if k not in removed:
            parent[root(int(a))] = root(int(b))
    return np.array([root(i) for i in range(n)])


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _meet(p1, d1, p2, d2, eps):
    """Intersection of two lines p + t d, or None when parallel."""
    den = _cross(d1, d2)
    if abs(den) < eps:
        return None
    t = _cross(p2 - p1, d2) / den
    return p1 + t * d1


def find_sections(model, r):
    """Cuts through rod r that give its force from one equation, fewest rods first: a list of
    dicts cut (rod indices, r first), part (particle indices of one side), point (the moment
    point, or None when the other cut rods are parallel: then `normal`, the direction across
    them)."""
    x = model.x0
    size = float(np.ptp(x, axis=0).max()) or 1.0
    eps = 1e-9
    nodes = model.rod_nodes
    d = x[nodes[:, 1]] - x[nodes[:, 0]]
    e = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    joints = np.unique(nodes.ravel())
    out = []
    others = [k for k in range(model.n_rods) if k != r]
    for n_other in range(1, MAX_CUT + 1):
        for combo in itertools.combinations(others, n_other):
            cut = (r,) + combo
            lab = _parts(model, set(cut))
            roots = np.unique(lab[joints])
            if len(roots) != 2:
                continue
            if any(lab[nodes[k, 0]] == lab[nodes[k, 1]] for k in cut):
                continue                       # a rod inside one part is not cut
            pts = [x[nodes[k, 0]] for k in combo]
            dirs = [e[k] for k in combo]
            point = normal = None
            if n_other >= 2:
                point = _meet(pts[0], dirs[0], pts[1], dirs[1], eps)
                if point is None:
                    if all(abs(_cross(dirs[0], dk)) < eps for dk in dirs):
                        normal = np.array([-dirs[0][1], dirs[0][0]])
                    else:
                        continue
                elif any(abs(_cross(point - p, dk)) > eps * size for p, dk in zip(pts[2:], dirs[2:])):
                    continue
            elif n_other == 1:
                normal = np.array([-dirs[0][1], dirs[0][0]])
            if point is not None and abs(_cross(point - x[nodes[r, 0]], e[r])) < 1e-6 * size:
                continue                       # the asked rod passes through the point
            if normal is not None and abs(float(normal @ e[r])) < 1e-6:
                continue
            for side in roots:
                part = [int(i) for i in joints if lab[i] == side]
                out.append({"cut": list(cut), "part": part, "point": point, "normal": normal})
        if out:
            break
    return out


def _straight(model, cut):
    """Whether one vertical line crosses every cut rod (the textbook section)."""
    xs = model.x0[model.rod_nodes[cut], 0]
    return xs.min(axis=1).max() < xs.max(axis=1).min() - 1e-9


def _best_section(model, cands, sections=False):
    """A straight vertical cut, then the part without supports if there is one, then the
    smaller part. sections: no cut around a single joint (that is the method of joints)."""
    if sections:                     # both sides more than one joint: a cut, not a joint's free body
        n = len(np.unique(model.rod_nodes))
        cands = [c for c in cands if 1 < len(c["part"]) < n - 1]
    def score(c):
        sup = bool(model.support[c["part"]].any())
        return (sup and not reactions_known(model), not _straight(model, c["cut"]), sup,
                len(c["part"]), c["part"])
    return min(cands, key=score) if cands else None


def section_solution(sol, r, cand):
    m = sol.model
    x, ids, rids = m.x0, m.particle_ids, m.rod_ids
    part = set(cand["part"])
    names = [ids[i] for i in cand["part"]]
    alone = len(names) == 1                      # a cut around one joint: the joint's free body
    lines = ([f"Free body of joint {names[0]} (rods {', '.join(rids[k] for k in cand['cut'])})."] if alone else
             [f"Cut through rods {', '.join(rids[k] for k in cand['cut'])} and keep the part with "
              f"{', '.join(names)}."])
    forces = []                                   # (particle, force vector [N], what)
    for i in cand["part"]:
        if np.any(sol.loads[i]):
            forces.append((i, sol.loads[i], "load"))
        if m.support[i].any():
            forces.append((i, sol.reaction[i], "reaction"))
    if any(w == "reaction" for _, _, w in forces):
        lines += reaction_lines(sol)
    for i, F, w in forces:
        lines.append(f"  {w} at {ids[i]}: ({_f(F[0] / KN)}, {_f(F[1] / KN)}) kN")

    def end_in_part(k):
        a, b = (int(v) for v in m.rod_nodes[k])
        return (a, b) if a in part else (b, a)
    i, j = end_in_part(r)
    e_r = (x[j] - x[i]) / np.hypot(*(x[j] - x[i]))         # a tension pulls the part along e_r
    other = ", ".join(rids[k] for k in cand["cut"][1:])
    if cand["point"] is not None:
        P = cand["point"]
        at = [ids[n] for n in range(m.n_particles) if np.allclose(x[n], P, atol=1e-9)]
        where = at[0] if at else f"({_f(P[0])}, {_f(P[1])}) m"
        lines.append(f"{other} meet at {where}: take moments about it (anticlockwise +, kN, m;")
        lines.append("  each term a force component times its signed arm: Fy·dx, Fx·(-dy)):")
        terms, total = [], 0.0
        for n, F, _ in forces:
            dx, dy = x[n] - P
            for comp, arm in ((F[1], dx), (F[0], -dy)):
                if abs(comp) > 0 and abs(arm) > 1e-12:
                    terms.append(f"({_f(comp / KN)})({_f(arm)})")
                    total += comp * arm
        arm = _cross(x[i] - P, e_r)
        lines.append(f"  ΣM = {' + '.join(terms) or '0'} + N·({_f(arm)}) = 0")
        N = -total / arm
        lines.append(f"  N·({_f(arm)}) = {_f(-total / KN)}  →  N({rids[r]}) = {_kn(N)} ({_state(N)})")
    else:
        n = cand["normal"]
        across = (f"resolve perpendicular to {other}" if len(cand["cut"]) == 2 else
                  f"{other} are parallel: resolve across them")
        lines.append(f"{across}, along ({_f(n[0])}, {_f(n[1])}) (a tension pulls the part along the rod; kN):")
        terms, total = [], 0.0
        for _, F, _ in forces:
            v = float(F @ n)
            if abs(v) > 0:
                terms.append(f"({_f(v / KN)})")
                total += v
        c = float(e_r @ n)
        lines.append(f"  ΣF = {' + '.join(terms) or '0'} + N·({c:.3f}) = 0")
        N = -total / c
        lines.append(f"  →  N({rids[r]}) = {_kn(N)} ({_state(N)})")
    return Worked(rids[r], "joints" if alone else "sections", float(N), lines,
                  cut=[] if alone else list(cand["cut"]), part=list(cand["part"]),
                  joints=list(cand["part"]) if alone else [],
                  point=None if cand["point"] is None else (float(cand["point"][0]), float(cand["point"][1])))


# ------------------------------------------------------------------------------ method of joints
def joint_steps(sol, target):
    """Joints solved one after the other (at most two unknown rods each), until `target` is
    known; only the steps it needs. [(joint, unknown rods, known rods used, values)] or None."""
    m = sol.model
    use_reactions = reactions_known(m)
    at = {i: [] for i in range(m.n_particles)}
    for k, (a, b) in enumerate(m.rod_nodes):
        at[int(a)].append(k)
        at[int(b)].append(k)
    known, steps, used = {}, [], set()
    ends = set(int(v) for v in m.rod_nodes[target])
    while target not in known:
        order = sorted(range(m.n_particles), key=lambda i: (i not in ends, i))
        for j in order:
            if j in used or not at[j] or (m.support[j].any() and not use_reactions):
                continue
            unk = [k for k in at[j] if k not in known]
            if not unk or len(unk) > 2:
                continue
            E = [_unit_from(m, k, j) for k in unk]
            if len(unk) == 2 and abs(_cross(E[0], E[1])) < 1e-9:
                continue
            b = -(sol.loads[j] + (sol.reaction[j] if m.support[j].any() else 0.0))
            for k in at[j]:
                if k in known:
                    b = b - known[k] * _unit_from(m, k, j)
            if len(unk) == 1:
                vals = [float(b @ E[0])]
            else:
                vals = list(np.linalg.solve(np.array(E).T, b))
            steps.append((j, unk, [k for k in at[j] if k in known], vals))
            known.update(dict(zip(unk, vals)))
            used.add(j)
            break
        else:
            return None
    need, keep = {target}, []
    for st in reversed(steps):
        if need & set(st[1]):
            keep.append(st)
            need |= set(st[2])
    return keep[::-1]


def _unit_from(m, k, j):
    """Unit vector of rod k from particle j towards its other end."""
    a, b = (int(v) for v in m.rod_nodes[k])
    o = b if a == j else a
    d = m.x0[o] - m.x0[j]
    return d / np.hypot(d[0], d[1])


def joints_solution(sol, r, steps):
    m = sol.model
    ids, rids = m.particle_ids, m.rod_ids
    lines = []
    if any(m.support[j].any() for j, *_ in steps):
        lines += reaction_lines(sol)
    lines.append("Joint by joint (a tension pulls the joint along the rod; kN):")
    value = None
    for j, unk, kn, vals in steps:
        lines.append(f"Joint {ids[j]}: unknown {', '.join(rids[k] for k in unk)}"
                     + (f"; known {', '.join(rids[k] for k in kn)}" if kn else ""))
        ext = sol.loads[j] + (sol.reaction[j] if m.support[j].any() else 0.0)
        for c, name in ((0, "ΣFx"), (1, "ΣFy")):
            terms = []
            for k in [k for k in range(m.n_rods) if j in m.rod_nodes[k]]:
                u = _unit_from(m, k, j)[c]
                if abs(u) < 1e-12:
                    continue
                label = f"N({rids[k]})" if k in unk else f"({_f(_known_value(steps, k) / KN)})"
                terms.append(f"{label}·({u:.3f})")
            if abs(ext[c]) > 0:
                terms.append(f"({_f(ext[c] / KN)})")
            if terms:
                lines.append(f"  {name} = {' + '.join(terms)} = 0")
        lines.append("  → " + ", ".join(f"N({rids[k]}) = {_kn(v)}" for k, v in zip(unk, vals)))
        if r in unk:
            value = vals[unk.index(r)]
    lines.append(f"N({rids[r]}) = {_kn(value)} ({_state(value)})")
    return Worked(rids[r], "joints", float(value), lines, joints=[s[0] for s in steps])


def _known_value(steps, k):
    for _, unk, _, vals in steps:
        if k in unk:
            return vals[unk.index(k)]
    raise KeyError(k)


# ---------------------------------------------------------------------------------- force method
def force_method_solution(sol, r):
    """Degree 1: release one rod (the asked one if the rest is stable) or one support
    component; N = N0 + X·n1 with X from compatibility."""
    m = sol.model
    rids, ids = m.rod_ids, m.particle_ids
    all_rods = np.arange(m.n_rods)
    L = m.rest_length
    flex = L / m.EA
    cands = [("rod", r)] + [("rod", k) for k in range(m.n_rods) if k != r] + \
            [("support", (i, c)) for i in range(m.n_particles) for c in range(2) if m.support[i, c]]
    for kind, what in cands:
        try:
            if kind == "rod":
                keep = all_rods[all_rods != what]
                N0 = statics.solve(m, F=sol.loads, rods=keep)["N"]
                a, b = (int(v) for v in m.rod_nodes[what])
                e = (m.x0[b] - m.x0[a]) / np.hypot(*(m.x0[b] - m.x0[a]))
                F1 = np.zeros_like(sol.loads)
                F1[a] += e
                F1[b] -= e
                n1 = statics.solve(m, F=F1, rods=keep)["N"]
                n1[what] = 1.0
                name = f"rod {rids[what]}"
                sup = m.support
            else:
                i, c = what
                sup = m.support.copy()
                sup[i, c] = False
                N0 = statics.solve(m, F=sol.loads, support=sup)["N"]
                F1 = np.zeros_like(sol.loads)
                F1[i, c] = 1.0
                n1 = statics.solve(m, F=F1, support=sup)["N"]
                name = f"the support {ids[i]}.{'xy'[c]}"
        except statics.Mechanism:
            continue
        d0 = float((N0 * n1 * flex).sum())
        d1 = float((n1 * n1 * flex).sum())
        X = -d0 / d1
        N = N0 + X * n1
        lines = [f"Statically indeterminate to degree 1: release {name}; X is its "
                 f"{'force (tension +)' if kind == 'rod' else 'reaction'}.",
                 "N = N0 + X·n1: N0 the forces of the released truss under the loads, n1 for a unit "
                 + ("pair of tensions in the cut rod." if kind == "rod" else "force there."),
                 "Compatibility (unit-load theorem): X = -Σ N0·n1·L/EA / Σ n1²·L/EA"]
        same = np.allclose(m.EA, m.EA[0])
        if same:
            lines.append(f"  EA = {m.EA[0]:.3e} N for every rod: X = -Σ N0·n1·L / Σ n1²·L")
        lines.append("  rod: N0 [kN], n1, L [m]")
        for k in range(m.n_rods):
            if abs(n1[k]) > 1e-12 or k == r:
                lines.append(f"  {rids[k]}: {_f(N0[k] / KN)}, {n1[k]:.3f}, {_f(L[k])}")
        s0 = d0 * (m.EA[0] if same else 1.0)
        s1 = d1 * (m.EA[0] if same else 1.0)
        lines.append(f"  X = -({_f(s0 / KN)}) / ({s1:.3f}) = {_kn(X)}")
        if kind == "rod" and what == r:
            lines.append(f"N({rids[r]}) = X = {_kn(N[r])} ({_state(N[r])})")
        else:
            lines.append(f"N({rids[r]}) = N0 + X·n1 = {_f(N0[r] / KN)} + ({_f(X / KN)})({n1[r]:.3f}) "
                         f"= {_kn(N[r])} ({_state(N[r])})")
        return Worked(rids[r], "force method", float(N[r]), lines,
                      released=[what] if kind == "rod" else [])
    return None


def stiffness_solution(sol, r):
    """Degree 2 or more: the direct-stiffness numbers, with equilibrium at one end as a check."""
    m = sol.model
    j = int(m.rod_nodes[r, 0])
    lines = [f"Statically indeterminate to degree {sol.check.indeterminacy}: the forces follow from "
             "equilibrium and compatibility at every joint together (direct stiffness, EA/L per rod).",
             f"Check at joint {m.particle_ids[j]} with the forces found:"]
    for k in range(m.n_rods):
        if j in m.rod_nodes[k]:
            lines.append(f"  N({m.rod_ids[k]}) = {_kn(sol.N[k])}")
    res = sol.loads[j] + (sol.reaction[j] if m.support[j].any() else 0.0)
    for k in range(m.n_rods):
        if j in m.rod_nodes[k]:
            res = res + sol.N[k] * _unit_from(m, k, j)
    lines.append(f"  ΣF at {m.particle_ids[j]} = ({_f(res[0] / KN)}, {_f(res[1] / KN)}) kN")
    lines.append(f"N({m.rod_ids[r]}) = {_kn(sol.N[r])} ({_state(sol.N[r])})")
    return Worked(m.rod_ids[r], "stiffness", float(sol.N[r]), lines, joints=[j])


# ---------------------------------------------------------------------------------------- choice
def worked_rod(sol, rod, method=None) -> Worked:
    """The worked solution of one rod's force (its value checked against the stiffness one)."""
    m = sol.model
    r = m.rod_ids.index(rod)
    w = None
    if sol.check.indeterminacy == 0:
        steps = joint_steps(sol, r)
        if method == "sections" or steps is None or len(steps) > 2:
            cand = _best_section(m, find_sections(m, r), sections=method == "sections")
            if cand is not None:
                w = section_solution(sol, r, cand)
        if w is None and steps is not None:
            w = joints_solution(sol, r, steps)
    elif sol.check.indeterminacy == 1:
        w = force_method_solution(sol, r)
    if w is None:
        w = stiffness_solution(sol, r)
    scale = max(float(np.abs(sol.N).max()), 1e-300)
    if abs(w.value - sol.N[r]) > 1e-6 * scale:
        raise AssertionError(f"worked solution of {rod} ({w.method}): {w.value} N, "
                             f"direct stiffness {sol.N[r]} N")
    return w
