"""Student exercises on a plane truss: the questions a scene supports, their answers from the
engine's solvers, and the grading of a student's answers with feedback that names the likely
mistake (see docs/exercises.md).

The problem is the scene's truss under its nodal loads at their full value (self-weight, moving
loads and rest-length pre-strain left out, as in engine/analysis/collapse.py). The answers come from
engine/analysis/check.py (indeterminacy, stability), engine/analysis/statics.py (reactions, rod forces and the
influence ordinates: the exact linear solution) and engine/analysis/collapse.py (first yield, collapse
factor: the event-to-event plastic path).

Forces are asked in kN (tension positive), influence ordinates in kN per kN of a downward load.
A number is right within REL_TOL of its value or REL_TOL of the largest value of its kind among
the problem's questions, whichever is larger.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from engine.analysis import collapse, statics
from engine.analysis.check import check_structure

FORMAT = "fpm-exercise/1"
GRADE_FORMAT = "fpm-grade/1"
KN = 1000.0                 # N per kN: every force on a sheet is in kN
REL_TOL = 0.01              # a number is right within 1% (see the module docstring)
UNITS = {"indeterminacy": "-", "stable": "-", "reaction": "kN", "rod_force": "kN",
         "first_yield": "-", "collapse_factor": "-", "influence": "kN/kN"}
NUMERIC = ("reaction", "rod_force", "collapse_factor", "influence")
MAX_ROD_QUESTIONS = 10      # rod forces asked of a lecturer's scene
MAX_REACTION_QUESTIONS = 6


class ExerciseError(ValueError):
    """Bad input for an exercise (one line naming the file and the place)."""


# ---------------------------------------------------------------------------------- the problem
def exercise_model(model):
    """The model as a problem: rest lengths equal to the initial distances (no pre-strain)."""
    d = model.x0[model.rod_nodes[:, 1]] - model.x0[model.rod_nodes[:, 0]]
    return model.with_changes(rest_length=np.sqrt((d ** 2).sum(axis=1)))


@dataclass
class Solution:
    """Everything the answers are read from."""
    model: object
    check: object               # StructureCheck
    loads: np.ndarray           # (N, 2) [N]
    N: np.ndarray | None        # (R,) rod forces [N], tension positive; None for a mechanism
    reaction: np.ndarray | None  # (N, 2) [N]
    plastic: dict | None        # collapse.event_to_event, when rods have yield limits


def solve_problem(model) -> Solution:
    model = exercise_model(model)
    c = check_structure(model)
    F = model.nodal_loads()
    N = R = None
    if c.stable:
        s = statics.solve(model, F=F)
        N, R = s["N"], s["reaction"]
    plastic = collapse.event_to_event(model) if (c.stable and model.has_yield and np.any(F)) else None
    return Solution(model, c, F, N, R, plastic)


def engine_solution(sol):
    """(N (R,), reaction (N, 2)) [N] from the engine itself: a run to static equilibrium in the
    linear range (the load scaled to a peak strain of 1e-5 and the results scaled back, as the
    force method's stages, engine/lessons/force_method.py). None for a mechanism. Needs Taichi."""
    if sol.N is None or not np.any(sol.loads):
        return None
    from engine.lessons.force_method import _run_stage
    m = sol.model
    out = _run_stage(m, np.arange(m.n_rods), m.support, sol.loads)
    return out["N"], out["R"]


def influence_ordinate(sol, rod, node):
    """Force in `rod` per unit downward load at `node` [N/N]."""
    m = sol.model
    F = np.zeros_like(sol.loads)
    F[m.particle_ids.index(node), -1] = -1.0
    return float(statics.solve(m, F=F)["N"][m.rod_ids.index(rod)])


def first_yield_group(sol):
    """The rod ids that reach their limits first (a tie: every one of them), or []."""
    if sol.plastic is None or not sol.plastic["order"]:
        return []
    return list(sol.plastic["order"][0])


def expected(sol, q):
    """The answer to one question, in its unit."""
    m, k = sol.model, q["kind"]
    if k == "indeterminacy":
        return int(sol.check.indeterminacy)
    if k == "stable":
        return bool(sol.check.stable)
    if k == "reaction":
        v = sol.reaction[m.particle_ids.index(q["node"]), "xy".index(q["component"])]
        return _round_off(v, np.abs(sol.reaction).max()) / KN
    if k == "rod_force":
        return _round_off(sol.N[m.rod_ids.index(q["rod"])], np.abs(sol.N).max()) / KN
    if k == "first_yield":
        return first_yield_group(sol)
    if k == "collapse_factor":
        return float(sol.plastic["collapse_lambda"])
    if k == "influence":
        return _round_off(influence_ordinate(sol, q["rod"], q["at"]), 1.0)
    raise ExerciseError(f"unknown question kind '{k}'")


def _round_off(v, scale):
    """0 for a value at round-off level of the largest of its kind (a zero-force member)."""
    return 0.0 if abs(v) <= 1e-9 * scale else float(v)


def answer_key(sol, questions) -> dict:
    return {q["id"]: expected(sol, q) for q in questions}


# ------------------------------------------------------------------------- questions of a scene
def deck_path(model):
    """The bottom chord as a deck: the lowest particles left to right, each joined to the next by
    a rod, both ends supported vertically; None when the truss has no such chord."""
    x = model.x0
    low = np.flatnonzero(np.isclose(x[:, 1], x[:, 1].min(), atol=1e-9))
    joined = {frozenset(map(int, p)) for p in model.rod_nodes}
    low = [int(i) for i in low[np.argsort(x[low, 0], kind="stable")] if
           any(int(i) in p for p in joined)]
    if len(low) < 3 or not all(frozenset((a, b)) in joined for a, b in zip(low, low[1:])):
        return None
    if not (model.support[low[0], 1] and model.support[low[-1], 1]):
        return None
    return low


def zero_force_rods(sol, rel=1e-9):
    if sol.N is None:
        return []
    top = max(float(np.abs(sol.N).max()), 1e-300)
    return [k for k in range(sol.model.n_rods) if abs(sol.N[k]) <= rel * top]


def _spread(items, n):
    """n items spread evenly over the list (its order kept)."""
    if len(items) <= n:
        return list(items)
    idx = sorted({int(round(i * (len(items) - 1) / (n - 1))) for i in range(n)})
    return [items[i] for i in idx]


def scene_questions(sol) -> list:
    """The questions a lecturer's scene supports, in a fixed order (ids q1, q2, ...)."""
    m = sol.model
    qs = [{"kind": "indeterminacy"}, {"kind": "stable"}]
    if sol.N is not None and np.any(sol.loads):
        sup = [(i, c) for i in range(m.n_particles) for c in range(2) if m.support[i, c]]
        for i, c in _spread(sup, MAX_REACTION_QUESTIONS):
            qs.append({"kind": "reaction", "node": m.particle_ids[i], "component": "xy"[c]})
        zero = zero_force_rods(sol)
        rods = zero[:2]
        rest = [k for k in range(m.n_rods) if k not in rods]
        rods = sorted(rods + _spread(rest, MAX_ROD_QUESTIONS - len(rods)))
        qs += [{"kind": "rod_force", "rod": m.rod_ids[k]} for k in rods]
        if sol.plastic is not None and first_yield_group(sol):
            qs.append({"kind": "first_yield"})
            if math.isfinite(sol.plastic["collapse_lambda"]):
                qs.append({"kind": "collapse_factor"})
        path = deck_path(m)
        if path is not None:
            at = path[len(path) // 2]
            on_path = {frozenset((a, b)) for a, b in zip(path, path[1:])}
            cand = [k for k in range(m.n_rods) if frozenset(map(int, m.rod_nodes[k])) not in on_path]
            if cand:
                F = np.zeros_like(sol.loads)
                F[at, 1] = -1.0
                n1 = statics.solve(m, F=F)["N"]
                k = max(cand, key=lambda r: (round(abs(n1[r]), 9), -r))
                qs.append({"kind": "influence", "rod": m.rod_ids[k], "at": m.particle_ids[at]})
    return number_questions(qs)


def number_questions(qs):
    out = []
    for n, q in enumerate(qs, 1):
        d = {"id": f"q{n}"}
        d.update(q)
        d["unit"] = UNITS[q["kind"]]
        out.append(d)
    return out


def question_text(q) -> str:
    """The question as printed on the sheet."""
    k = q["kind"]
    if k == "indeterminacy":
        return "Degree of static indeterminacy (negative for a mechanism)"
    if k == "stable":
        return "Is the truss stable? (true / false)"
    if k == "reaction":
        return f"Reaction at {q['node']}, {q['component']} component (+{q['component']} positive) [kN]"
    if k == "rod_force":
        how = " (method of sections)" if q.get("method") == "sections" else ""
        return f"Force in rod {q['rod']}, tension positive{how} [kN]"
    if k == "first_yield":
        return "Which rod yields first as the loads grow in proportion? (rod id)"
    if k == "collapse_factor":
        return "Load factor at plastic collapse [-]"
    if k == "influence":
        return f"Influence line of {q['rod']}: its force for a unit downward load at {q['at']} [kN/kN]"
    return k


# ------------------------------------------------------------------------------------- grading
def read_answers(doc, problems, file):
    """Validate a parsed answers file against the exercise: {pid: {qid: answer}}; None for a
    missing answer. ExerciseError (one line: file and place) for anything malformed."""
    if doc is None:
        doc = {}
    if not isinstance(doc, dict):
        raise ExerciseError(f"{file}: expected a mapping of problem ids to answers, "
                            f"e.g. {{p1: {{q1: 0}}}}, got {_type(doc)}")
    by_id = {p["id"]: p for p in problems}
    out = {p["id"]: {} for p in problems}
    for pid, ans in doc.items():
        if str(pid) not in by_id:
            raise ExerciseError(f"{file}: {pid}: no problem '{pid}' in the exercise "
                                f"(it has {', '.join(by_id)})")
        pid = str(pid)
        if ans is None:
            continue
        if not isinstance(ans, dict):
            raise ExerciseError(f"{file}: {pid}: expected a mapping of question ids to answers, got {_type(ans)}")
        qs = {q["id"]: q for q in by_id[pid]["questions"]}
        for qid, v in ans.items():
            if str(qid) not in qs:
                raise ExerciseError(f"{file}: {pid}.{qid}: no question '{qid}' in problem {pid}")
            out[pid][str(qid)] = _answer_value(v, qs[str(qid)], f"{file}: {pid}.{qid}")
    return out


def _type(v):
    return {dict: "a mapping", list: "a list", str: f"the text '{v}'", bool: f"{v}".lower()}.get(
        type(v), type(v).__name__)


def _answer_value(v, q, place):
    k = q["kind"]
    if v is None:
        return None
    if k == "stable":
        if isinstance(v, bool):
            return v
        raise ExerciseError(f"{place}: expected true or false, got {_type(v)}")
    if k == "first_yield":
        if isinstance(v, (str, int)) and not isinstance(v, bool):
            return str(v)
        raise ExerciseError(f"{place}: expected a rod id, got {_type(v)}")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        unit = "" if q["unit"] == "-" else f" in {q['unit']}"
        raise ExerciseError(f"{place}: expected a number{unit}, got {_type(v)}")
    if not math.isfinite(v):
        raise ExerciseError(f"{place}: expected a finite number, got {v}")
    if k == "indeterminacy":
        if v != int(v):
            raise ExerciseError(f"{place}: expected a whole number, got {v}")
        return int(v)
    return float(v)


def kind_scale(key, questions):
    """Largest |value| of each numeric kind among the questions (the floor of the tolerance)."""
    out = {}
    for q in questions:
        v = key[q["id"]]
        if q["kind"] in NUMERIC:
            out[q["kind"]] = max(out.get(q["kind"], 0.0), abs(v))
    return out


def is_close(given, value, floor):
    return abs(given - value) <= max(REL_TOL * abs(value), REL_TOL * floor, 1e-12)


def grade_problem(sol, questions, answers, engine=None) -> dict:
    """{qid: {correct, expected, given, feedback}} (and `engine`, the engine's own value of a
    reaction or rod force, when `engine` = engine_solution(sol) is given)."""
    key = answer_key(sol, questions)
    scale = kind_scale(key, questions)
    # only zeros asked of a kind: the floor from all of the problem's values of that kind
    whole = {"rod_force": lambda: np.abs(sol.N).max() / KN, "reaction": lambda: np.abs(sol.reaction).max() / KN,
             "influence": lambda: 1.0, "collapse_factor": lambda: 0.0}
    scale = {k: (v if v > 0 else float(whole[k]())) for k, v in scale.items()}
    hints = Hints(sol, questions, key)
    out = {}
    for q in questions:
        exp, given = key[q["id"]], answers.get(q["id"])
        k = q["kind"]
        if given is None:
            ok, fb = False, "no answer"
        elif k in ("indeterminacy", "stable"):
            ok = given == exp
            fb = "" if ok else hints.structure(q, given, exp)
        elif k == "first_yield":
            ok = given in exp
            fb = "" if ok else hints.first_yield(given, exp)
        else:
            ok = is_close(given, exp, scale[k])
            fb = "" if ok else hints.number(q, given, exp, scale[k])
        out[q["id"]] = {"correct": bool(ok), "expected": _clean(exp), "given": _clean(given),
                        "feedback": fb}
        if engine is not None and k in ("reaction", "rod_force"):
            m = sol.model
            v = (engine[0][m.rod_ids.index(q["rod"])] if k == "rod_force" else
                 engine[1][m.particle_ids.index(q["node"]), "xy".index(q["component"])])
            out[q["id"]]["engine"] = _clean(float(v) / KN)
    return out


def _clean(v):
    """Answers as JSON values, floats to 10 significant digits (the same bytes everywhere)."""
    if isinstance(v, float):
        return float(f"{v:.10g}") + 0.0
    if isinstance(v, list) and len(v) == 1:
        return v[0]
    return v


def _fmt(v, unit=""):
    s = f"{v:.4g}"
    return f"{s} {unit}".rstrip() if unit not in ("", "-") else s


class Hints:
    """Feedback naming the likely mistake behind a wrong answer."""

    def __init__(self, sol, questions, key):
        self.sol, self.m = sol, sol.model
        self.key = key
        m = self.m
        # every other value a student might have given by mistake, with its name
        self.others = {"reaction": [], "rod_force": [], "influence": []}
        if sol.N is not None:
            for k, rid in enumerate(m.rod_ids):
                self.others["rod_force"].append((f"the force in rod {rid}", sol.N[k] / KN, ("rod", rid)))
            for i, pid in enumerate(m.particle_ids):
                for c in range(2):
                    if m.support[i, c]:
                        self.others["reaction"].append((f"the reaction {pid}.{'xy'[c]}",
                                                        sol.reaction[i, c] / KN, ("node", pid, "xy"[c])))
        self._influence_rows = {}
        # lengths a moment arm is made of: rod lengths and the rods' horizontal and vertical spans
        d = m.x0[m.rod_nodes[:, 1]] - m.x0[m.rod_nodes[:, 0]]
        L = np.concatenate([np.hypot(d[:, 0], d[:, 1]), np.abs(d[:, 0]), np.abs(d[:, 1])])
        self.lengths = sorted({round(float(v), 9) for v in L if v > 1e-9})

    def _influence_others(self, rod):
        """The ordinates of `rod` at every other free particle (a wrong node)."""
        if rod not in self._influence_rows:
            m = self.m
            free = [i for i in range(m.n_particles) if not m.support[i, 1]]
            F = np.zeros((len(free), m.n_particles, 2))
            for p, i in enumerate(free):
                F[p, i, 1] = -1.0
            from engine.analysis.stiffness_sparse import solve_many
            N, _ = solve_many(m, F)
            r = m.rod_ids.index(rod)
            self._influence_rows[rod] = [(f"the ordinate for the load at {m.particle_ids[i]}",
                                          float(N[p, r]), ("node", m.particle_ids[i]))
                                         for p, i in enumerate(free)]
        return self._influence_rows[rod]

    def number(self, q, given, exp, floor):
        k, unit = q["kind"], q["unit"]
        close = lambda a, b: is_close(a, b, floor) and (b != 0 or a == 0)
        what = {"rod_force": "the rod", "reaction": "the reaction"}.get(k, "the value")
        if exp != 0 and close(-given, exp):
            if k == "rod_force":
                return (f"sign: {q['rod']} is in {'tension' if exp > 0 else 'compression'} "
                        f"({_fmt(exp, unit)}); tension is positive")
            if k == "reaction":
                return f"sign: the reaction acts along {'+' if exp > 0 else '-'}{q['component']} ({_fmt(exp, unit)})"
            return f"sign: the value is {_fmt(exp, unit)}"
        if exp != 0 and unit == "kN":
            for f, words in ((KN, "this looks like newtons; the unit is kN (divide by 1000)"),
                             (1 / KN, "off by 1000: the unit is kN")):
                if close(given, exp * f) or close(-given, exp * f):
                    sign = "" if close(given, exp * f) else "; the sign is wrong too"
                    return f"units: {words}{sign} ({_fmt(exp, unit)})"
        if exp != 0:
            for f in (2.0, 0.5):
                if close(given, exp * f) or close(-given, exp * f):
                    sign = "" if close(given, exp * f) else ", and the sign"
                    return (f"a factor of 2: your value is {'twice' if f == 2 else 'half'} "
                            f"{what}{sign} ({_fmt(exp, unit)}); check the shares of the load "
                            f"and the angle of the rods")
        if k == "collapse_factor" and self.sol.plastic is not None:
            lam1 = self.sol.plastic["first_yield_lambda"]
            if close(given, lam1):
                return (f"that is the load factor at first yield ({_fmt(lam1)}); the truss "
                        f"carries more until enough rods yield to form a mechanism ({_fmt(exp)})")
        mine = (("rod", q.get("rod")) if k == "rod_force" else
                ("node", q.get("node"), q.get("component")) if k == "reaction" else ("node", q.get("at")))
        pool = self._influence_others(q["rod"]) if k == "influence" else self.others.get(k, [])
        for name, v, tag in pool:
            if tag == mine or abs(v) < 1e-9 * max(floor, 1e-300):
                continue
            if close(given, v) or close(-given, v):
                sign = "" if close(given, v) else " with the sign changed"
                if k == "influence":
                    return f"wrong node: that is {name}{sign}; the load is at {q['at']}"
                node = "wrong rod" if k == "rod_force" else "wrong node or component"
                return f"{node}: that is {name}{sign} ({_fmt(exp, unit)} expected)"
        if exp == 0 and k == "rod_force":
            return ("a zero-force member: at one of its joints the other rods are collinear (or "
                    "the joint has two rods and no load), so equilibrium across them gives 0")
        if exp != 0 and k in ("rod_force", "reaction") and given != 0:
            ratio = abs(given / exp)
            for a, b in itertools.permutations(self.lengths, 2):
                if abs(ratio - a / b) <= REL_TOL * a / b and abs(a / b - 1) > 0.05:
                    return (f"a moment arm: your value is {_fmt(a / b)} times the answer, the ratio of "
                            f"lengths {_fmt(a, 'm')} and {_fmt(b, 'm')}; check the perpendicular "
                            f"distance of each force from the moment point ({_fmt(exp, unit)})")
        off = (given - exp) / exp * 100 if exp != 0 else None
        tail = f", {off:+.0f}%" if off is not None and abs(off) < 1e4 else ""
        return f"expected {_fmt(exp, unit)}{tail}"

    def structure(self, q, given, exp):
        c = self.sol.check
        if q["kind"] == "stable":
            return ("it is stable: no mechanism" if exp else f"it is not: {c.message}")
        words = f"m + r - 2j = {c.rods} + {c.restraints} - 2·{c.joints} = {c.indeterminacy}"
        if given == c.rods - 2 * c.joints:
            return f"count the support restraints r too: {words}"
        if given == -exp:
            return f"sign: {words}"
        return words + ("" if c.stable else f"; {c.message}")

    def first_yield(self, given, exp):
        m, p = self.m, self.sol.plastic
        first = " or ".join(exp)
        if given not in m.rod_ids:
            return f"no rod '{given}' in this problem; {first} yields first"
        for e in p["events"][1:]:
            if given in e["yielded"]:
                return (f"{given} yields later, at load factor {_fmt(e['lambda'])}; {first} "
                        f"reaches its limit first, at {_fmt(p['first_yield_lambda'])}")
        return f"{given} stays below its limit up to collapse; {first} yields first"


def grade(problems, answers, engine=None) -> dict:
    """problems: [(problem dict, Solution)]; answers from read_answers; engine: {pid:
    engine_solution(...)} or None. The fpm-grade/1 document; with the engine's solutions, also
    `engine`: {pid: the largest difference of its rod forces and reactions from the exact
    linear ones, relative to the largest}."""
    out, score, total = {}, 0, 0
    agree = {}
    for p, sol in problems:
        e = (engine or {}).get(p["id"])
        g = grade_problem(sol, p["questions"], answers.get(p["id"], {}), e)
        out[p["id"]] = g
        score += sum(v["correct"] for v in g.values())
        total += len(g)
        if e is not None:
            top = max(float(np.abs(sol.N).max()), float(np.abs(sol.reaction).max()), 1e-300)
            diff = max(float(np.abs(e[0] - sol.N).max()), float(np.abs(e[1] - sol.reaction).max()))
            agree[p["id"]] = {"max_difference": float(f"{diff / top:.3g}")}
    doc = {"format": GRADE_FORMAT, "score": score, "total": total, "problems": out}
    if engine is not None:
        doc["engine"] = agree
    return doc
