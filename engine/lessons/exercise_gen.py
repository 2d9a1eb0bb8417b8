"""Random textbook truss problems for student exercises (see docs/exercises.md): Pratt, Howe,
Warren and K bridge trusses, a roof truss, a cantilever and small "simple" trusses, statically
determinate or indeterminate (a second pin, or a second diagonal in a panel), now and then an
unstable one (asked only whether it is stable and its degree). Dimensions are whole metres and
loads multiples of 5 kN. Every draw comes from one numpy Generator: the same seed gives the
same problems.
"""
from __future__ import annotations

import numpy as np

from engine.lessons import exercise as ex
from engine.lessons.exercise_worked import find_sections, reactions_known
from engine.model.model import build_model
from engine.model.scene import parse_scene

KINDS = ("pratt", "howe", "warren", "k", "roof", "cantilever", "simple")
TITLES = {"pratt": "Pratt truss", "howe": "Howe truss", "warren": "Warren truss", "k": "K truss",
          "roof": "Roof truss", "cantilever": "Cantilever truss", "simple": "Simple truss"}
EA = 2.0e9                  # [N] every rod (steel, about 100 cm²)
DAMPING, MASS_PER_LENGTH = 1.0e5, 78.5   # for the engine run of the scene (as scenes/pratt_bridge.yaml)
PIN, ROLLER = ["x", "y"], ["y"]


def _pick(rng, items):
    return items[int(rng.integers(len(items)))]


# ------------------------------------------------------------------------------------ geometry
def _girder(kind, n, w, h):
    """Bottom chord L0..Ln on y = 0; Pratt/Howe top chord U1..U(n-1) with inclined end posts."""
    nodes = {f"L{i}": (i * w, 0) for i in range(n + 1)}
    rods = [(f"L{i}", f"L{i + 1}") for i in range(n)]
    if kind == "warren":
        nodes.update({f"U{i + 1}": ((i + 0.5) * w, h) for i in range(n)})
        rods += [(f"U{i + 1}", f"U{i + 2}") for i in range(n - 1)]
        for i in range(n):
            rods += [(f"L{i}", f"U{i + 1}"), (f"U{i + 1}", f"L{i + 1}")]
        return nodes, rods
    nodes.update({f"U{i}": (i * w, h) for i in range(1, n)})
    rods += [(f"U{i}", f"U{i + 1}") for i in range(1, n - 1)]
    rods += [("L0", "U1"), (f"U{n - 1}", f"L{n}")]
    rods += [(f"L{i}", f"U{i}") for i in range(1, n)]
    for i in range(1, n - 1):
        left = i + 1 <= n / 2
        pratt = (f"U{i}", f"L{i + 1}") if left else (f"L{i}", f"U{i + 1}")
        howe = (f"L{i}", f"U{i + 1}") if left else (f"U{i}", f"L{i + 1}")
        rods.append(pratt if kind == "pratt" else howe)
    return nodes, rods


def _k_truss(n, w, h):
    """Rectangular panels with end verticals; the interior verticals but the middle one split at
    mid-height (M1, ...), a K in each inner panel, one diagonal in each end panel."""
    nodes = {}
    rods = []
    for i in range(n + 1):
        nodes[f"L{i}"], nodes[f"U{i}"] = (i * w, 0), (i * w, h)
    for i in range(n):
        rods += [(f"L{i}", f"L{i + 1}"), (f"U{i}", f"U{i + 1}")]
    rods += [("L0", "U0"), (f"L{n}", f"U{n}")]
    for i in range(1, n):
        if i == n // 2:
            rods.append((f"L{i}", f"U{i}"))
            continue
        nodes[f"M{i}"] = (i * w, h / 2)
        rods += [(f"L{i}", f"M{i}"), (f"M{i}", f"U{i}")]
    rods += [("L0", "U1"), (f"U{n - 1}", f"L{n}")]
    for i in range(1, n - 1):
        apex = i if i + 1 <= n / 2 else i + 1
        far = i + 1 if apex == i else i
        rods += [(f"M{apex}", f"U{far}"), (f"M{apex}", f"L{far}")]
    return nodes, rods


def _roof(w, h):
    """Four panels of w, ridge h at mid-span; rafters L0-U1-U2-U3-L4, verticals, two diagonals."""
    nodes = {f"L{i}": (i * w, 0) for i in range(5)}
    nodes.update({"U1": (w, h / 2), "U2": (2 * w, h), "U3": (3 * w, h / 2)})
    rods = [(f"L{i}", f"L{i + 1}") for i in range(4)]
    rods += [("L0", "U1"), ("U1", "U2"), ("U2", "U3"), ("U3", "L4")]
    rods += [("L1", "U1"), ("L2", "U2"), ("L3", "U3"), ("U1", "L2"), ("U3", "L2")]
    return nodes, rods


def _cantilever(n, w, h):
    """Wall at x = 0 (L0 and U0 pinned); n panels, verticals, alternating diagonals."""
    nodes = {f"L{i}": (i * w, 0) for i in range(n + 1)}
    nodes.update({f"U{i}": (i * w, h) for i in range(n + 1)})
    rods = [(f"L{i}", f"L{i + 1}") for i in range(n)] + [(f"U{i}", f"U{i + 1}") for i in range(n)]
    rods += [(f"L{i}", f"U{i}") for i in range(1, n + 1)]
    rods += [(f"U{i}", f"L{i + 1}") if i % 2 == 0 else (f"L{i}", f"U{i + 1}") for i in range(n)]
    return nodes, rods


def _simple(rng, w, h):
    if rng.random() < 0.5:          # a triangle
        return {"L0": (0, 0), "L1": (2 * w, 0), "U1": (w, h)}, [("L0", "L1"), ("L0", "U1"), ("U1", "L1")]
    nodes = {"L0": (0, 0), "L1": (w, 0), "L2": (2 * w, 0), "U1": (w, h)}
    return nodes, [("L0", "L1"), ("L1", "L2"), ("L0", "U1"), ("U1", "L2"), ("L1", "U1")]


# --------------------------------------------------------------------------------------- draws
def _draw(rng, kind):
    """(nodes, rods, supports, loaded particles and their loads [kN])."""
    w, h = int(_pick(rng, [2, 3, 4, 5])), int(_pick(rng, [2, 3, 4]))
    load = lambda: 5 * int(rng.integers(1, 7))           # 5..30 kN
    if kind in ("pratt", "howe"):
        n = int(_pick(rng, [4, 6]))
        nodes, rods = _girder(kind, n, w, h)
    elif kind == "warren":
        n, w = int(_pick(rng, [3, 4, 5])), int(_pick(rng, [2, 4, 6]))     # top joints on whole metres
        nodes, rods = _girder(kind, n, w, h)
    elif kind == "k":
        n, h = int(_pick(rng, [4, 6])), int(_pick(rng, [4, 6]))
        nodes, rods = _k_truss(n, w, h)
    elif kind == "roof":
        n, h = 4, int(_pick(rng, [2, 4, 6]))
        nodes, rods = _roof(w, h)
    elif kind == "cantilever":
        n = int(_pick(rng, [2, 3, 4]))
        nodes, rods = _cantilever(n, w, h)
    else:
        nodes, rods = _simple(rng, w, h)
        n = 2 if "L2" in nodes else 1
    if kind == "cantilever":
        supports = {"L0": PIN, "U0": PIN}
        loaded = [f"L{n}"] + ([f"L{int(rng.integers(1, n))}"] if n > 1 and rng.random() < 0.5 else [])
        loads = {p: (0, -load()) for p in loaded}
        if rng.random() < 0.3:
            loads[f"U{n}"] = (5 * int(rng.integers(1, 3)), 0)
        return nodes, rods, supports, loads, (w, h)
    last = "L1" if kind == "simple" and n == 1 else f"L{n}"
    supports = {"L0": PIN, last: ROLLER}
    if kind == "roof":
        deck = ["U1", "U2", "U3"]
    elif kind == "simple":
        deck = ["U1"] if n == 1 else _pick(rng, [["U1"], ["L1"], ["L1", "U1"]])
    else:
        inner = [f"L{i}" for i in range(1, n)]
        k = int(rng.integers(max(1, len(inner) - 2), len(inner) + 1))
        deck = sorted(rng.choice(inner, size=k, replace=False).tolist(), key=lambda s: int(s[1:]))
    loads = {p: (0, -load()) for p in deck}
    if rng.random() < 0.35:
        tops = sorted(p for p in nodes if p.startswith("U"))
        xs = [nodes[t][0] for t in tops]
        tops = [t for t in tops if nodes[t][0] in (min(xs), max(xs))]    # at an end: drawn outside
        p = _pick(rng, tops)
        fx = 5 * int(rng.integers(1, 3))
        loads[p] = (fx, loads.get(p, (0, 0))[1])
    return nodes, rods, supports, loads, (w, h)


def _indeterminate(rng, kind, nodes, rods, supports):
    """One redundant: the roller becomes a pin, or a second diagonal crosses a panel."""
    panels = [(a, b) for a, b in rods if a[0] != b[0] and a[1:] != b[1:] and {a[0], b[0]} == {"L", "U"}
              and abs(int(a[1:]) - int(b[1:])) == 1 and "U0" not in (a, b)]
    crossing = []
    for a, b in panels:
        i, j = int(a[1:]), int(b[1:])
        other = (f"{a[0]}{j}", f"{b[0]}{i}")
        if other[0] in nodes and other[1] in nodes and other not in rods and other[::-1] not in rods:
            crossing.append(other)
    if kind in ("pratt", "howe", "cantilever") and crossing and (kind == "cantilever" or rng.random() < 0.7):
        extra = _pick(rng, crossing)
        i, j = sorted(int(v[1:]) for v in extra)
        partner = next(r for r in rods if {r[0][1:], r[1][1:]} == {str(i), str(j)} and r[0][0] != r[1][0])
        return nodes, rods + [extra], supports, [partner, extra]
    supports = {p: PIN for p in supports}
    return nodes, rods, supports, None


def _unstable(rng, kind, nodes, rods, supports):
    """A mechanism: a diagonal left out, or both supports rollers."""
    diag = [r for r in rods if r[0][1:] != r[1][1:] and r[0][0] != r[1][0]]
    if kind in ("pratt", "howe", "cantilever") and diag and rng.random() < 0.6:
        gone = _pick(rng, diag)
        return nodes, [r for r in rods if r != gone], supports
    return nodes, rods, {p: ROLLER for p in supports}


def scene_doc(title, nodes, rods, supports, loads, yield_force=None, brace=None):
    """The scene document. yield_force [N]: every rod's limit; brace: (rods, their lower limit
    [N]) — the crossed diagonals of a panel, weaker than the rest (their own material)."""
    mat = {"EA": EA, "damping": DAMPING, "mass_per_length": MASS_PER_LENGTH}
    if yield_force is not None and np.isfinite(yield_force):
        mat["yield_tension"] = mat["yield_compression"] = float(yield_force)
    mats = {"steel": mat}
    braced = set()
    if brace is not None:
        braced = set(brace[0])
        mats["brace"] = dict(mat, yield_tension=float(brace[1]), yield_compression=float(brace[1]))
        mats = {"brace": mats["brace"], "steel": mat}
    parts = []
    for pid in sorted(nodes, key=lambda s: ("LMU".index(s[0]), int(s[1:]))):
        d = {"id": pid, "pos": [float(nodes[pid][0]), float(nodes[pid][1])]}
        if pid in supports:
            d["support"] = list(supports[pid])
        parts.append(d)
    return {"format": "fpm-scene/1", "name": title,
            "description": "A generated exercise: EA the same for every rod, self-weight neglected.",
            "simulation": {"dt": "auto", "integrator": "verlet", "duration": 20.0,
                           "stop": "equilibrium", "tolerance": 1.0e-7},
            "materials": mats,
            "particles": parts,
            "rods": [{"id": a + b, "nodes": [a, b], "material": "brace" if (a, b) in braced else "steel"}
                     for a, b in rods],
            "loads": [{"node": p, "force": [float(f[0]) * ex.KN, float(f[1]) * ex.KN]}
                      for p, f in sorted(loads.items())],
            "view": {"scale": 200, "force_unit": "kN"}}


def collapse_path(doc):
    return _solution(doc).plastic


def _solution(doc):
    return ex.solve_problem(build_model(parse_scene(doc)))


def random_problem(rng, kind, require_sections=False, allow_unstable=True):
    """(scene document, questions without ids, Solution) of one generated problem."""
    nodes, rods, supports, loads, _ = _draw(rng, kind)
    u = rng.random()
    variant = "determinate"
    panel = None
    if not require_sections and u < 0.3:
        variant = "indeterminate"
        nodes, rods, supports, panel = _indeterminate(rng, kind, nodes, rods, supports)
    elif not require_sections and allow_unstable and u > 0.88:
        variant = "unstable"
        nodes, rods, supports = _unstable(rng, kind, nodes, rods, supports)
    title = TITLES[kind]             # the variant is not named: it is what some questions ask
    doc = scene_doc(title, nodes, rods, supports, loads)
    sol = _solution(doc)
    if variant == "unstable" or not sol.check.stable:
        return doc, [{"kind": "indeterminacy"}, {"kind": "stable"}], sol
    m = sol.model
    yield_force = None
    if rng.random() < (0.8 if sol.check.indeterminacy > 0 else 0.45):
        round10 = lambda v: 10 * int(np.ceil(v / ex.KN / 10)) * ex.KN
        brace = None
        k = [m.rod_ids.index(a + b) for a, b in panel] if panel is not None else []
        if k and float(np.abs(sol.N[k]).max()) > 0.2 * float(np.abs(sol.N).max()):
            # the crossed panel's diagonals weaker than the rest: they yield first, and the
            # truss carries more until both have (redistribution), the rest staying elastic
            weak = round10(float(np.abs(sol.N[k]).max()) * rng.uniform(1.3, 2.0))
            path = collapse_path(scene_doc(title, nodes, rods, supports, loads, np.inf, (panel, weak)))
            others = np.ones(m.n_rods, bool)
            others[k] = False
            last = path["events"][-1]["N"]
            yield_force = round10(1.3 * float(np.abs(last[others]).max()))
            brace = (panel, weak)
        else:
            yield_force = round10(float(np.abs(sol.N).max()) * rng.uniform(1.3, 2.5))
        doc = scene_doc(title, nodes, rods, supports, loads, yield_force, brace)
        sol = _solution(doc)
        m = sol.model
    qs = [{"kind": "indeterminacy"}]
    if rng.random() < 0.3:
        qs.append({"kind": "stable"})
    sup = [(p, c) for p in sorted(supports) for c in supports[p]]
    if not any(abs(sol.reaction[m.particle_ids.index(p), "xy".index(c)]) > 1e-6 for p, c in sup if c == "x"):
        sup = [s for s in sup if s[1] == "y"]          # no horizontal reaction to find
    picks = rng.choice(len(sup), size=min(len(sup), int(rng.integers(1, 3))), replace=False)
    qs += [{"kind": "reaction", "node": sup[i][0], "component": sup[i][1]} for i in sorted(picks)]
    asked = set()
    if sol.check.indeterminacy == 0:
        cand = [k for k in range(m.n_rods) if abs(sol.N[k]) > 1e-6 * ex.KN]
        chords = [k for k in cand if m.rod_ids[k][0] == m.rod_ids[k][2]]   # L..L or U..U
        pool = [chords[i] for i in rng.permutation(len(chords))]
        pool += [k for k in (cand[i] for i in rng.permutation(len(cand))) if k not in chords]
        k = next((k for k in pool if _section_ok(m, k)), None)             # tried in a seeded order
        if k is not None:
            qs.append({"kind": "rod_force", "rod": m.rod_ids[k], "method": "sections"})
            asked.add(k)
    zero = [k for k in ex.zero_force_rods(sol) if k not in asked]
    if zero and rng.random() < 0.7:
        k = zero[int(rng.integers(len(zero)))]
        qs.append({"kind": "rod_force", "rod": m.rod_ids[k]})
        asked.add(k)
    rest = [k for k in range(m.n_rods) if k not in asked]
    for k in sorted(rng.choice(rest, size=min(len(rest), int(rng.integers(1, 3))), replace=False)):
        qs.append({"kind": "rod_force", "rod": m.rod_ids[int(k)]})
    if yield_force is not None and ex.first_yield_group(sol):
        qs.append({"kind": "first_yield"})
        p = sol.plastic
        reserve = p["collapse_lambda"] > 1.02 * p["first_yield_lambda"]     # redistribution after first yield
        if (reserve or rng.random() < 0.3) and np.isfinite(p["collapse_lambda"]):
            qs.append({"kind": "collapse_factor"})
    path = ex.deck_path(m) if kind in ("pratt", "howe", "warren", "k") else None
    if path is not None and rng.random() < 0.7:
        at = path[int(rng.integers(1, len(path) - 1))]
        F = np.zeros_like(sol.loads)
        F[at, 1] = -1.0
        from engine.analysis import statics
        n1 = statics.solve(m, F=F)["N"]
        on = {frozenset((a, b)) for a, b in zip(path, path[1:])}
        cand = [k for k in range(m.n_rods) if abs(n1[k]) > 1e-6 and frozenset(map(int, m.rod_nodes[k])) not in on]
        if cand:
            k = cand[int(rng.integers(len(cand)))]
            qs.append({"kind": "influence", "rod": m.rod_ids[k], "at": m.particle_ids[at]})
    return doc, qs, sol


def _section_ok(m, k):
    """A section gives rod k's force from one equation with the reactions known, or on a part
    without supports."""
    n = len(np.unique(m.rod_nodes))
    return any(1 < len(c["part"]) < n - 1 and (reactions_known(m) or not m.support[c["part"]].any())
               for c in find_sections(m, k))


def random_exercise(n, seed):
    """[(problem id, scene document, questions with ids, Solution)] of n problems. The first is
    statically determinate with a rod asked by the method of sections."""
    rng = np.random.default_rng(seed)
    kinds = []
    while len(kinds) < n:
        kinds += [KINDS[i] for i in rng.permutation(len(KINDS))]
    if kinds[0] == "simple":          # too small for a cut that is not one joint's free body
        kinds[0], kinds[1] = kinds[1], kinds[0]
    out = []
    for p in range(n):
        doc, qs, sol = random_problem(rng, kinds[p], require_sections=p == 0, allow_unstable=p > 0)
        out.append((f"p{p + 1}", doc, ex.number_questions(qs), sol))
    return out
