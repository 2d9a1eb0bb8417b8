"""`fpm exercise`: student exercises with grading (see docs/exercises.md).

    fpm exercise SCENE -o DIR                      the questions a lecturer's scene supports
    fpm exercise --random N [--seed S] -o DIR      N generated textbook trusses
    fpm exercise check DIR/exercise.json ANSWERS.yaml [-o grade.json] [--solution FILE.pdf]

DIR gets exercise.json, sheet.pdf, sheet.png (the first page) and sheet-K.png per page,
answers-template.yaml and the scene of every problem (pN.yaml). Grading writes the fpm-grade/1
document and a PDF (with a PNG per page) of the grade and a worked solution for each rod asked.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys

MAX_RANDOM = 50


def add_parser(sub):
    r = sub.add_parser("exercise", help="a student exercise sheet from a scene or generated; grade answers",
                       epilog="examples: fpm exercise scenes/pratt_bridge.yaml -o ex/ | "
                              "fpm exercise --random 3 --seed 7 -o ex/ | "
                              "fpm exercise check ex/exercise.json answers.yaml -o grade.json")
    r.add_argument("items", nargs="*", metavar="SCENE | check EXERCISE ANSWERS",
                   help="a scene file; or 'check', the exercise.json and the answers file")
    r.add_argument("--random", type=int, metavar="N", help=f"N generated problems (1..{MAX_RANDOM})")
    r.add_argument("--seed", type=int, default=None, metavar="S", help="seed of --random (default 1)")
    r.add_argument("-o", dest="out", metavar="DIR|FILE",
                   help="the exercise folder; with check, the fpm-grade/1 file (default: stdout)")
    r.add_argument("--solution", metavar="FILE.pdf",
                   help="check: the worked solutions (default: solution.pdf beside exercise.json)")
    r.add_argument("--no-engine", action="store_true",
                   help="check: grade against the exact linear solution only (no engine runs)")
    r.set_defaults(func=cmd_exercise)


def cmd_exercise(args):
    from tools.cli_helpers import InputError
    items = list(args.items)
    if items and items[0] == "check":
        if len(items) != 3:
            raise InputError("exercise check: expected EXERCISE.json and ANSWERS.yaml "
                             "(fpm exercise check DIR/exercise.json answers.yaml)")
        if args.random is not None or args.seed is not None:
            raise InputError("exercise check: --random and --seed make an exercise; give them without 'check'")
        return cmd_check(items[1], items[2], args.out, args.solution, engine=not args.no_engine)
    for opt, given in (("--solution", args.solution), ("--no-engine", args.no_engine)):
        if given:
            raise InputError(f"{opt}: only with 'fpm exercise check'")
    if (args.random is None) == (len(items) != 1):
        raise InputError("exercise: give one SCENE or --random N (fpm exercise SCENE -o DIR)")
    if args.random is not None and not 1 <= args.random <= MAX_RANDOM:
        raise InputError(f"--random: expected 1..{MAX_RANDOM} problems, got {args.random}")
    if args.seed is not None and args.random is None:
        raise InputError("--seed: only with --random")
    if args.seed is not None and args.seed < 0:
        raise InputError(f"--seed: expected a whole number ≥ 0, got {args.seed}")
    if not args.out:
        raise InputError("exercise: -o DIR is required (the folder the sheet is written to)")
    from tools.cli_helpers import check_output_path
    check_output_path("-o", args.out, folder=True, create_parents=True)
    if args.random is not None:
        seed = 1 if args.seed is None else args.seed
        from engine.lessons.exercise_gen import random_exercise
        problems = [(pid, doc, scene_text(doc), qs, sol) for pid, doc, qs, sol in random_exercise(args.random, seed)]
    else:
        seed = None
        problems = [_scene_problem(items[0])]
    files = make_files(problems, seed)
    os.makedirs(args.out, exist_ok=True)
    _write_all(args.out, files, pages=("sheet",))
    n_q = sum(len(p[3]) for p in problems)
    print(f"fpm exercise: {len(problems)} problem{'s' * (len(problems) != 1)}, {n_q} questions; "
          f"{os.path.join(args.out, 'sheet.pdf')}", file=sys.stderr)
    return 0


# ------------------------------------------------------------------------------------ making
def _scene_problem(path):
    from engine.lessons.exercise import scene_questions, solve_problem
    from engine.model.model import build_model
    from engine.model.scene import SceneError
    from tools.cli_helpers import load
    from tools.shipped import resolve_scene
    path = resolve_scene(path)                   # a shipped scene by its short name
    scene = load(path)
    if scene.dim != 2:
        raise SceneError(f"{path}: dimension: exercises are plane trusses (dimension 2), got {scene.dim}")
    if not scene.rod_ids:
        raise SceneError(f"{path}: rods: an exercise needs a truss (the scene has no rods)")
    if "arrays" in scene.raw:
        raise SceneError(f"{path}: arrays: an exercise lists its particles and rods in the scene file")
    with open(path, "rb") as f:
        text = f.read().decode("utf-8")
    sol = solve_problem(build_model(scene))
    if sol.N is not None and not sol.loads.any():
        print(f"fpm exercise: {os.path.basename(path)} has no fixed nodal loads (moving loads, "
              "gravity and schedules are not part of an exercise): only the structure is asked",
              file=sys.stderr)
    return "p1", scene.raw, text, scene_questions(sol), sol


def scene_text(doc):
    """A generated scene as a hand-written one looks: one line per particle, rod and load."""
    out = []
    for key, v in doc.items():
        if isinstance(v, list):
            out.append(f"{key}:")
            out += [f"  - {_flow(item)}" for item in v]
        elif isinstance(v, dict):
            out.append(f"{key}:")
            out += [f"  {k}: {_flow(x)}" for k, x in v.items()]
        else:
            out.append(f"{key}: {_flow(v)}")
    return "\n".join(out) + "\n"


def _flow(v):
    """A value in YAML flow style that YAML 1.1 and 1.2 loaders read alike."""
    import re
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_flow(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_flow(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v != 0 and not 1e-3 <= abs(v) < 1e6:
            m, e = f"{v:.10e}".split("e")
            m = m.rstrip("0")
            return f"{m}0e{e}" if m.endswith(".") else f"{m}e{e}"     # 2.0e+09
        return repr(v)
    s = str(v)
    if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_ .,()/-]*", s) and s not in ("true", "false", "null", "yes", "no") \
            and not s.endswith(" "):
        return s if ", " not in s else json.dumps(s, ensure_ascii=False)
    return json.dumps(s, ensure_ascii=False)


def _sha(text):
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def make_files(problems, seed):
    """{file name: bytes} of an exercise: problems [(pid, scene doc, scene text, questions, Solution)]."""
    from engine.lessons.exercise import FORMAT, question_text
    from render.exercise_sheet import render_pages, sheet_figure
    ex = {"format": FORMAT, "seed": seed, "problems": []}
    files = {}
    tmpl = ["# Answers to exercise.json: replace each null by your answer.",
            "# Forces in kN, tension positive; stable: true or false; first_yield: a rod id.", ""]
    for pid, doc, text, qs, sol in problems:
        name = f"{pid}.yaml"
        files[name] = text.encode("utf-8")
        ex["problems"].append({"id": pid, "scene": name, "title": str(doc.get("name", pid)),
                               "scene_sha256": _sha(text), "questions": qs})
        tmpl.append(f"{pid}:   # {doc.get('name', '')}")
        for q in qs:
            tmpl.append(f"  {q['id']}: null   # {question_text(q)}")
    files["exercise.json"] = (json.dumps(ex, indent=1) + "\n").encode("utf-8")
    files["answers-template.yaml"] = ("\n".join(tmpl) + "\n").encode("utf-8")
    pdf, pngs = render_pages(lambda: [sheet_figure(pid, str(doc.get("name", pid)), sol.model, sol.loads, qs)
                                      for pid, doc, _, qs, sol in problems])
    files["sheet.pdf"] = pdf
    files["sheet.png"] = pngs[0]
    for k, png in enumerate(pngs, 1):
        files[f"sheet-{k}.png"] = png
    return files


def _write_all(folder, files, pages=()):
    """Every file complete or not at all (each written to a temporary name and renamed); then
    page images of an earlier, longer document (PREFIX-K.png for each prefix in `pages`, K past
    the pages written) are removed, so that the folder shows one document."""
    import re
    from engine.run.result import atomic_path
    for name, data in files.items():
        with atomic_path(os.path.join(folder, name)) as tmp:
            with open(tmp, "wb") as f:
                f.write(data)
    for prefix in pages:
        pat = re.compile(re.escape(prefix) + r"-(\d+)\.png")
        for name in os.listdir(folder):
            if pat.fullmatch(name) and name not in files:
                os.unlink(os.path.join(folder, name))


# ----------------------------------------------------------------------------------- grading
class _Ctx:
    """parse_yaml's error sink: one line naming the file."""

    def __init__(self, path):
        self.file = os.path.basename(path)

    def fail(self, place, msg):
        from engine.lessons.exercise import ExerciseError
        raise ExerciseError(f"{self.file}: {place}: {msg}" if place else f"{self.file}: {msg}")


def read_exercise(path):
    """[(problem dict, Solution)] from exercise.json and its scene files; InputError on anything wrong."""
    from engine.lessons.exercise import FORMAT, solve_problem
    from engine.model.model import build_model
    from engine.model.scene import SceneError, load_scene
    from tools.cli_helpers import InputError
    name = os.path.basename(path)
    try:
        with open(path, "rb") as f:
            doc = json.loads(f.read().decode("utf-8"))
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}")
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{name}: not an exercise file (not JSON: {str(e).splitlines()[0]})")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"{name}: format: expected '{FORMAT}'")
    probs = doc.get("problems")
    if not isinstance(probs, list) or not probs:
        raise InputError(f"{name}: problems: expected a list of problems")
    folder = os.path.dirname(os.path.abspath(path))
    out = []
    for k, p in enumerate(probs):
        place = f"{name}: problems[{k}]"
        if not isinstance(p, dict) or not isinstance(p.get("id"), str) or not isinstance(p.get("scene"), str) \
                or not isinstance(p.get("questions"), list):
            raise InputError(f"{place}: expected id, scene and questions")
        spath = os.path.join(folder, p["scene"])
        try:
            with open(spath, "rb") as f:
                text = f.read().decode("utf-8")
        except OSError as e:
            raise InputError(f"{place}.scene: cannot read {p['scene']}: {e.strerror}")
        except UnicodeDecodeError:
            raise InputError(f"{place}.scene: {p['scene']} is not UTF-8 text")
        if "scene_sha256" in p and p["scene_sha256"] != _sha(text):
            raise InputError(f"{place}.scene: {p['scene']} changed since the exercise was made")
        try:
            scene = load_scene(spath, text)
        except SceneError as e:
            raise InputError(str(e))
        if scene.dim != 2 or not scene.rod_ids:
            raise InputError(f"{place}.scene: {p['scene']} is not a plane truss (dimension 2 with rods)")
        sol = solve_problem(build_model(scene))
        _check_questions(sol, p, place)
        out.append((p, sol))
    return out


def _check_questions(sol, p, place):
    import numpy as np
    from engine.lessons.exercise import UNITS
    from tools.cli_helpers import InputError
    m = sol.model
    for k, q in enumerate(p["questions"]):
        where = f"{place}.questions[{k}]"
        if not isinstance(q, dict) or q.get("kind") not in UNITS or not isinstance(q.get("id"), str):
            raise InputError(f"{where}: expected an id and a kind ({', '.join(UNITS)})")
        kind = q["kind"]
        if kind in ("rod_force", "influence") and q.get("rod") not in m.rod_ids:
            raise InputError(f"{where}.rod: no rod '{q.get('rod')}' in {p['scene']}")
        if kind == "reaction" and (q.get("node") not in m.particle_ids or q.get("component") not in ("x", "y")):
            raise InputError(f"{where}: expected a supported node and component x or y")
        if kind == "influence" and q.get("at") not in m.particle_ids:
            raise InputError(f"{where}.at: no particle '{q.get('at')}' in {p['scene']}")
        needs_forces = kind in ("reaction", "rod_force", "influence", "first_yield", "collapse_factor")
        if needs_forces and sol.N is None:
            raise InputError(f"{where}: {kind} asked of an unstable truss ({sol.check.message})")
        if kind in ("first_yield", "collapse_factor") and sol.plastic is None:
            raise InputError(f"{where}: {kind} asked of a truss with no yield limits")
        if kind == "collapse_factor" and not np.isfinite(sol.plastic["collapse_lambda"]):
            raise InputError(f"{where}: collapse_factor asked of a truss that never collapses")
        if kind == "first_yield" and not sol.plastic["order"]:
            raise InputError(f"{where}: first_yield asked of a truss where no rod reaches its limit")


def read_answers_file(path, problems):
    from engine.lessons.exercise import ExerciseError, read_answers
    from engine.model.limits import decode_text, parse_yaml
    from tools.cli_helpers import InputError
    ctx = _Ctx(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}")
    try:
        text = decode_text(ctx, data, "YAML answers like {p1: {q1: 0}}")
        return read_answers(parse_yaml(ctx, text), [p for p, _ in problems], ctx.file)
    except ExerciseError as e:
        raise InputError(str(e))


def cmd_check(ex_path, answers_path, out, solution, engine=True):
    from tools.cli_helpers import InputError, check_output_path, write_json
    if out:
        check_output_path("-o", out)
    folder = os.path.dirname(os.path.abspath(ex_path))
    solution = solution or os.path.join(folder, "solution.pdf")
    if not solution.lower().endswith(".pdf"):
        raise InputError(f"--solution: expected a .pdf file name, got '{solution}'")
    check_output_path("--solution", solution)
    inputs = {os.path.realpath(ex_path): ex_path, os.path.realpath(answers_path): answers_path}
    for opt, path in (("-o", out), ("--solution", solution)):
        if path and os.path.realpath(path) in inputs:
            raise InputError(f"{opt} {path}: is an input of the check; give another file name")
    problems = read_exercise(ex_path)
    answers = read_answers_file(answers_path, problems)
    from engine.lessons.exercise import engine_solution, grade
    runs = None
    if engine:
        from tools.backend import init
        init("cpu")
        runs = {p["id"]: engine_solution(sol) for p, sol in problems}
    g = grade(problems, answers, runs)
    files = solution_files(problems, g, solution)
    write_json(out, g)
    _write_all(os.path.dirname(os.path.abspath(solution)), files, pages=(os.path.basename(solution)[:-4],))
    agree = ""
    if g.get("engine"):
        worst = max(v["max_difference"] for v in g["engine"].values())
        agree = f"; engine runs vs exact: largest difference {worst:.1e} of the largest force"
    print(f"fpm exercise check: {g['score']} of {g['total']} right{agree}; worked solutions in {solution}",
          file=sys.stderr)
    return 0


def solution_files(problems, g, solution):
    from engine.lessons.exercise_worked import worked_rod
    from render.exercise_sheet import render_pages, solution_figure, summary_figure
    titles = {p["id"]: p.get("title", "") for p, _ in problems}

    def figures():
        figs = [summary_figure(g, titles)]
        for p, sol in problems:
            for q in p["questions"]:
                if q["kind"] == "rod_force":
                    w = worked_rod(sol, q["rod"], q.get("method"))
                    figs.append(solution_figure(p["id"], q, sol.model, sol.loads, w,
                                                g["problems"][p["id"]][q["id"]]))
        return figs
    pdf, pngs = render_pages(figures)
    base = os.path.basename(solution)[:-4]
    files = {os.path.basename(solution): pdf}
    for k, png in enumerate(pngs, 1):
        files[f"{base}-{k}.png"] = png
    return files
