"""Student exercises (docs/exercises.md): every answer of generated and lecturer sheets against an
independent solve written here (NumPy direct stiffness from the YAML text; the collapse factor by
the static theorem as a linear program), grading with its feedback, bad answer files, and the
same bytes for the same seed."""
import json
import math
import os

import numpy as np
import pytest
import yaml
from scipy.optimize import linprog

from engine.lessons import exercise as ex
from engine.lessons.exercise_gen import random_exercise
from engine.lessons.exercise_worked import worked_rod
from tools.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PRATT = os.path.join(ROOT, "scenes", "pratt_bridge.yaml")


# --------------------------------------------------------------------- an independent solver
class Truss:
    """A plane truss read from scene YAML text with PyYAML, solved by direct stiffness."""

    def __init__(self, text):
        d = yaml.safe_load(text)
        mats = d.get("materials", {})
        self.ids = [p["id"] for p in d["particles"]]
        self.x = np.array([[float(c) for c in p["pos"]] for p in d["particles"]])
        self.fix = np.array([[c in p.get("support", []) for c in "xy"] for p in d["particles"]])
        self.rods, self.rod_ids, self.EA, self.fy = [], [], [], []
        for r in d["rods"]:
            props = dict(mats.get(r.get("material"), {}))
            props.update(r)
            self.rods.append([self.ids.index(n) for n in r["nodes"]])
            self.rod_ids.append(r["id"])
            self.EA.append(float(props["EA"]))
            self.fy.append((float(props.get("yield_tension", np.inf)), float(props.get("yield_compression", np.inf))))
        self.F = np.zeros((len(self.ids), 2))
        for ld in d.get("loads", []):
            self.F[self.ids.index(ld["node"])] += [float(c) for c in ld["force"]]
        n = len(self.ids)
        self.B = np.zeros((len(self.rods), 2 * n))         # elongation = B u
        self.L = np.zeros(len(self.rods))
        for k, (i, j) in enumerate(self.rods):
            dv = self.x[j] - self.x[i]
            self.L[k] = np.hypot(*dv)
            e = dv / self.L[k]
            self.B[k, 2 * i:2 * i + 2], self.B[k, 2 * j:2 * j + 2] = -e, e
        self.free = ~self.fix.reshape(-1)

    @property
    def degree(self):
        return len(self.rods) + int(self.fix.sum()) - 2 * len(self.ids)

    @property
    def stable(self):
        Bf = self.B[:, self.free]
        return np.linalg.matrix_rank(Bf) == Bf.shape[1]

    def solve(self, F=None):
        F = self.F if F is None else F
        K = self.B.T @ np.diag(np.array(self.EA) / self.L) @ self.B
        u = np.zeros(2 * len(self.ids))
        f = self.free
        u[f] = np.linalg.solve(K[np.ix_(f, f)], F.reshape(-1)[f])
        N = np.array(self.EA) / self.L * (self.B @ u)
        R = (K @ u - F.reshape(-1)).reshape(-1, 2) * self.fix
        return N, R

    def unit_down(self, node):
        F = np.zeros_like(self.F)
        F[self.ids.index(node), 1] = -1.0
        return F

    def collapse_factor(self):
        """Static theorem: the largest λ with B_fᵀ N = λ F_f and every |N| within its limits."""
        R = len(self.rods)
        c = np.zeros(R + 1)
        c[-1] = -1.0
        A = np.hstack([self.B[:, self.free].T, -self.F.reshape(-1)[self.free, None]])
        bounds = [(-fc, ft) for ft, fc in self.fy] + [(0, None)]
        res = linprog(c, A_eq=A, b_eq=np.zeros(A.shape[0]), bounds=bounds, method="highs")
        assert res.status == 0
        return res.x[-1]


def independent_answer(t, q):
    k = q["kind"]
    if k == "indeterminacy":
        return t.degree
    if k == "stable":
        return t.stable
    N, R = t.solve()
    if k == "reaction":
        return R[t.ids.index(q["node"]), "xy".index(q["component"])] / 1000
    if k == "rod_force":
        return N[t.rod_ids.index(q["rod"])] / 1000
    if k == "influence":
        return t.solve(t.unit_down(q["at"]))[0][t.rod_ids.index(q["rod"])]
    lim = np.array([ft if n > 0 else fc for n, (ft, fc) in zip(N, t.fy)])
    with np.errstate(divide="ignore"):
        lam = lim / np.abs(N)
    if k == "first_yield":
        return [t.rod_ids[r] for r in np.flatnonzero(np.isclose(lam, lam.min(), rtol=1e-9))]
    if k == "collapse_factor":
        return t.collapse_factor()
    raise AssertionError(k)


def assert_matches(t, q, got, where):
    want = independent_answer(t, q)
    if isinstance(want, (bool, np.bool_, int)) or q["kind"] == "first_yield":
        assert got == want if q["kind"] != "first_yield" else sorted(got) == sorted(want), (where, got, want)
    else:
        scale = 1e-9 * max(1.0, abs(want))
        assert abs(got - want) <= max(1e-7 * abs(want), scale), (where, q, got, want)


# --------------------------------------------------------------------------------- the sheets
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_every_generated_answer_matches_an_independent_solve(seed):
    from tools.exercise_cmd import scene_text
    kinds = set()
    sections = 0
    for pid, doc, qs, sol in random_exercise(7, seed):
        t = Truss(scene_text(doc))
        key = ex.answer_key(sol, qs)
        asks_forces = any(q["kind"] not in ("indeterminacy", "stable") for q in qs)
        if asks_forces:
            assert t.stable, (seed, pid)                    # forces only of stable trusses
        for q in qs:
            assert_matches(t, q, key[q["id"]], (seed, pid, q["id"]))
            kinds.add(q["kind"])
            if q.get("method") == "sections":
                sections += 1
                assert worked_rod(sol, q["rod"], "sections").method == "sections"
            if q["kind"] == "rod_force":          # the worked solution's number, independently
                w = worked_rod(sol, q["rod"], q.get("method"))
                assert w.value / 1000 == pytest.approx(independent_answer(t, q), rel=1e-7, abs=1e-9)
        assert doc["name"]
    assert sections >= 1
    assert {"indeterminacy", "reaction", "rod_force"} <= kinds


def test_generated_kinds_and_variants_over_seeds():
    names, degrees, unstable = set(), set(), 0
    for seed in range(1, 9):
        for pid, doc, qs, sol in random_exercise(7, seed):
            names.add(doc["name"].split(" (")[0])
            degrees.add(sol.check.indeterminacy)
            unstable += not sol.check.stable
            for p in doc["particles"]:                     # round dimensions, loads of 5 kN steps
                assert all(float(c) == int(c) for c in p["pos"])
            for ld in doc["loads"]:
                assert all(float(f) % 5000 == 0 for f in ld["force"])
    assert names == {"Pratt truss", "Howe truss", "Warren truss", "K truss", "Roof truss",
                     "Cantilever truss", "Simple truss"}
    assert {0, 1} <= degrees and unstable > 0


def test_lecturer_scene_questions_match_an_independent_solve():
    from engine.model.model import build_model
    from tools.cli_helpers import load
    sol = ex.solve_problem(build_model(load(PRATT)))
    qs = ex.scene_questions(sol)
    with open(PRATT) as f:
        t = Truss(f.read())
    key = ex.answer_key(sol, qs)
    for q in qs:
        assert_matches(t, q, key[q["id"]], q["id"])
    kinds = [q["kind"] for q in qs]
    assert kinds[:2] == ["indeterminacy", "stable"] and "influence" in kinds
    rods = {q["rod"]: key[q["id"]] for q in qs if q["kind"] == "rod_force"}
    assert rods["L2U2"] == 0.0                             # the zero-force member is asked
    # hand values of the four-panel Pratt truss: L4.y from moments about L0
    # (10·4 + 15·8 + 10·12 + 4·4) / 16 = 18.5 kN; U1U2 by a section about L2: −23 kN
    assert key[next(q["id"] for q in qs if q.get("node") == "L4")] == pytest.approx(18.5, rel=1e-12)
    assert rods["U1U2"] == pytest.approx(-23.0, rel=1e-12)


# ------------------------------------------------------------------------------ the commands
def _answers(ex_dir, mode="right"):
    from tools.exercise_cmd import read_exercise
    out = {}
    for p, sol in read_exercise(os.path.join(ex_dir, "exercise.json")):
        key = ex.answer_key(sol, p["questions"])
        a = {}
        for q in p["questions"]:
            v = key[q["id"]]
            if q["kind"] == "first_yield":
                v = v[0]
            elif q["kind"] in ("rod_force", "reaction") and v != 0:
                v = {"right": v, "sign": -v, "units": v * 1000}[mode]
            a[q["id"]] = v
        out[p["id"]] = a
    return out


@pytest.fixture(scope="module")
def sheet(tmp_path_factory):
    d = tmp_path_factory.mktemp("ex") / "sheet"
    assert main(["exercise", "--random", "3", "--seed", "7", "-o", str(d)]) == 0
    return d


def test_sheet_files(sheet):
    names = set(os.listdir(sheet))
    assert {"exercise.json", "sheet.pdf", "sheet.png", "answers-template.yaml",
            "p1.yaml", "p2.yaml", "p3.yaml", "sheet-1.png", "sheet-2.png", "sheet-3.png"} <= names
    doc = json.loads((sheet / "exercise.json").read_text())
    assert doc["format"] == "fpm-exercise/1" and doc["seed"] == 7
    assert [p["id"] for p in doc["problems"]] == ["p1", "p2", "p3"]
    for p in doc["problems"]:
        for q in p["questions"]:
            assert q["unit"] == ex.UNITS[q["kind"]]
    pdf = (sheet / "sheet.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page\n") + pdf.count(b"/Type /Page ") >= 3 \
        or pdf.count(b"/Type /Page") >= 4                 # 3 pages + the /Pages node
    assert b"CreationDate" not in pdf
    tmpl = yaml.safe_load((sheet / "answers-template.yaml").read_text())
    assert set(tmpl) == {"p1", "p2", "p3"} and all(v is None for a in tmpl.values() for v in a.values())
    from PIL import Image
    im = Image.open(sheet / "sheet-1.png")
    assert im.size == (827, 1169)
    # the drawing is there: dark rod pixels and red load arrows in the upper half
    a = np.asarray(im.convert("RGB"))[: 1169 // 2].astype(int)
    assert (a.sum(axis=2) < 150).sum() > 2000
    assert ((a[..., 0] > 150) & (a[..., 1] < 90) & (a[..., 2] < 90)).sum() > 100


def test_same_seed_same_bytes(sheet, tmp_path):
    d = tmp_path / "again"
    assert main(["exercise", "--random", "3", "--seed", "7", "-o", str(d)]) == 0
    for name in os.listdir(sheet):
        if name.startswith("solution"):
            continue
        assert (d / name).read_bytes() == (sheet / name).read_bytes(), name
    e = tmp_path / "other"
    assert main(["exercise", "--random", "3", "--seed", "8", "-o", str(e)]) == 0
    assert (e / "exercise.json").read_bytes() != (sheet / "exercise.json").read_bytes()


def _grade(sheet, tmp_path, answers, name, command=False):
    """Through the command (the grade file and the worked solutions written), or the same
    reading and grading without drawing the pages."""
    a = tmp_path / f"{name}.yaml"
    a.write_text(yaml.safe_dump(answers))
    if not command:
        from tools.exercise_cmd import read_answers_file, read_exercise
        problems = read_exercise(str(sheet / "exercise.json"))
        return json.loads(json.dumps(ex.grade(problems, read_answers_file(str(a), problems))))
    g = tmp_path / f"{name}.json"
    assert main(["exercise", "check", str(sheet / "exercise.json"), str(a), "-o", str(g),
                 "--solution", str(tmp_path / f"{name}.pdf")]) == 0
    return json.loads(g.read_text())


def test_grading_right_sign_and_units(sheet, tmp_path):
    right = _grade(sheet, tmp_path, _answers(sheet, "right"), "right", command=True)
    assert right["format"] == "fpm-grade/1"
    assert right["score"] == right["total"] > 0
    assert all(v["feedback"] == "" for p in right["problems"].values() for v in p.values())
    # the engine's own runs to equilibrium (linear range, tolerance 1e-10 on the residual) beside
    # the exact solution: measured 3e-5..7e-5 of the largest force; 1e-3 leaves room
    assert set(right["engine"]) == set(right["problems"])
    assert all(0 < v["max_difference"] < 1e-3 for v in right["engine"].values())
    for pid, qs in right["problems"].items():
        top = max(abs(v["expected"]) for v in qs.values() if "engine" in v)
        for v in qs.values():
            if "engine" in v:
                assert abs(v["engine"] - v["expected"]) <= 1e-3 * top, (pid, v)
    for mode, word in (("sign", "sign:"), ("units", "units:")):
        g = _grade(sheet, tmp_path, _answers(sheet, mode), mode)
        changed = 0
        for pid, qs in g["problems"].items():
            for qid, v in qs.items():
                forced = isinstance(v["expected"], float) and v["given"] != v["expected"]
                if forced:
                    changed += 1
                    assert not v["correct"] and v["feedback"].startswith(word), (mode, pid, qid, v)
                else:
                    assert v["correct"], (mode, pid, qid, v)
        assert changed > 0 and g["score"] == g["total"] - changed
    # the worked solutions: a summary page and one page per rod asked
    n_rods = sum(q["kind"] == "rod_force" for p in json.loads((sheet / "exercise.json").read_text())["problems"]
                 for q in p["questions"])
    pngs = [f for f in os.listdir(tmp_path) if f.startswith("right-") and f.endswith(".png")]
    assert len(pngs) == 1 + n_rods
    assert (tmp_path / "right.pdf").read_bytes().startswith(b"%PDF")


def test_missing_answers_are_wrong(sheet, tmp_path):
    a = _answers(sheet)
    del a["p2"]
    a["p1"] = {k: v for k, v in list(a["p1"].items())[1:]}
    g = _grade(sheet, tmp_path, a, "missing")
    assert g["problems"]["p1"]["q1"] == {"correct": False, "expected": g["problems"]["p1"]["q1"]["expected"],
                                         "given": None, "feedback": "no answer"}
    assert not any(v["correct"] for v in g["problems"]["p2"].values())


@pytest.mark.parametrize("text, place", [
    ("p1: [1, 2\n", "line"),
    ("- 1\n- 2\n", "expected a mapping"),
    ("p9: {q1: 0}\n", "p9"),
    ("p1: {q99: 0}\n", "p1.q99"),
    ("p1: {q1: zero}\n", "p1.q1"),
    ("p1: {q1: 0.5}\n", "p1.q1"),
    ("p1: [0, 1]\n", "p1"),
])
def test_bad_answers_file(sheet, tmp_path, capsys, text, place):
    a = tmp_path / "bad.yaml"
    a.write_text(text)
    g = tmp_path / "grade.json"
    assert main(["exercise", "check", str(sheet / "exercise.json"), str(a), "-o", str(g),
                 "--solution", str(tmp_path / "s.pdf")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.yaml" in err and place in err, err
    assert not g.exists() and not (tmp_path / "s.pdf").exists()


def test_bad_answer_types_by_kind(sheet, tmp_path, capsys):
    doc = json.loads((sheet / "exercise.json").read_text())
    for p in doc["problems"]:
        for q in p["questions"]:
            bad = {"stable": 1, "indeterminacy": True, "rod_force": "12 kN", "reaction": [1],
                   "first_yield": 3.5, "collapse_factor": "two", "influence": {"a": 1}}[q["kind"]]
            a = tmp_path / "bad.yaml"
            a.write_text(yaml.safe_dump({p["id"]: {q["id"]: bad}}))
            assert main(["exercise", "check", str(sheet / "exercise.json"), str(a),
                         "--solution", str(tmp_path / "s.pdf")]) == 2
            err = capsys.readouterr().err
            assert f"bad.yaml: {p['id']}.{q['id']}: expected" in err, err


def test_changed_scene_and_bad_exercise(sheet, tmp_path, capsys):
    import shutil
    d = tmp_path / "copy"
    shutil.copytree(sheet, d)
    (d / "p1.yaml").write_text((d / "p1.yaml").read_text().replace("-5000.0", "-6000.0").replace(
        "-10000.0", "-11000.0").replace("-15000.0", "-16000.0").replace("-20000.0", "-21000.0")
        .replace("-25000.0", "-26000.0").replace("-30000.0", "-31000.0"))
    a = tmp_path / "a.yaml"
    a.write_text("p1: {q1: 0}\n")
    assert main(["exercise", "check", str(d / "exercise.json"), str(a)]) == 2
    assert "p1.yaml changed" in capsys.readouterr().err
    (d / "exercise.json").write_text("{not json")
    assert main(["exercise", "check", str(d / "exercise.json"), str(a)]) == 2
    assert "exercise.json: not an exercise file" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["exercise", "--random", "0", "-o", "X"], "--random"),
    (["exercise", "--random", "2"], "-o DIR"),
    (["exercise", "check", "a.json"], "exercise check"),
    (["exercise", "--seed", "3", "-o", "X"], "SCENE or --random"),
    (["exercise", "scenes/nope.yaml", "-o", "X"], "nope.yaml"),
])
def test_bad_command_lines(tmp_path, capsys, argv, words):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err


# ------------------------------------------------------------------------------- the feedback
@pytest.fixture(scope="module")
def pratt():
    from engine.model.model import build_model
    from tools.cli_helpers import load
    sol = ex.solve_problem(build_model(load(PRATT)))
    return sol, ex.scene_questions(sol)


def _feedback(pratt, qid, given):
    sol, qs = pratt
    return ex.grade_problem(sol, qs, {qid: given})[qid]


def _qid(qs, **kw):
    return next(q["id"] for q in qs if all(q.get(k) == v for k, v in kw.items()))


def test_feedback_names_the_mistake(pratt):
    sol, qs = pratt
    u1u2 = _qid(qs, rod="U1U2")                       # −23 kN
    assert _feedback(pratt, u1u2, -23.1)["correct"]   # within 1%
    assert not _feedback(pratt, u1u2, -23.5)["correct"]
    assert _feedback(pratt, u1u2, 23.0)["feedback"].startswith("sign: U1U2 is in compression")
    assert _feedback(pratt, u1u2, -23000.0)["feedback"].startswith("units:")
    assert _feedback(pratt, u1u2, -46.0)["feedback"].startswith("a factor of 2")
    # −23.33 kN is the force in L0U1: a wrong rod
    assert "L0U1" in _feedback(pratt, u1u2, -23.33)["feedback"]
    ry = _qid(qs, node="L4", component="y")           # 18.5 kN; 16.5 kN is L0.y
    assert "wrong node" in _feedback(pratt, ry, 16.5)["feedback"]
    assert "L0.y" in _feedback(pratt, ry, 16.5)["feedback"]
    zero = _qid(qs, rod="L2U2")
    assert _feedback(pratt, zero, 0.1)["correct"]     # 1% of the largest rod force asked (26.2 kN)
    assert "zero-force" in _feedback(pratt, zero, 3.0)["feedback"]
    inf = _qid(qs, kind="influence")
    assert _feedback(pratt, inf, 1.0)["feedback"].startswith("sign")
    assert _feedback(pratt, _qid(qs, kind="indeterminacy"), 2)["feedback"].startswith("m + r - 2j = 13 + 3 - 2·8")
    assert _feedback(pratt, _qid(qs, kind="stable"), False)["feedback"].startswith("it is stable")


def test_feedback_moment_arm(pratt):
    """An answer off by a ratio of two lengths of the truss (and matching nothing else) is
    blamed on a moment arm."""
    sol, qs = pratt
    h = ex.Hints(sol, qs, ex.answer_key(sol, qs))
    q = next(q for q in qs if q.get("rod") == "U1U2")
    exp = -23.0
    tried = 0
    for a in h.lengths:
        for b in h.lengths:
            r = a / b
            if abs(r - 1) < 0.05 or abs(r - 2) < 0.05 or abs(r - 0.5) < 0.05:
                continue
            given = exp * r
            if any(ex.is_close(abs(given), abs(v), 26.16) for _, v, _ in h.others["rod_force"]):
                continue
            fb = ex.grade_problem(sol, qs, {q["id"]: given})[q["id"]]["feedback"]
            assert fb.startswith("a moment arm"), (a, b, fb)
            tried += 1
    assert tried > 0


def test_first_yield_and_collapse_feedback():
    """A degree-1 truss with yield limits: the first-yield factor and the collapse factor
    differ; the feedback tells them apart."""
    for seed in range(1, 30):
        for pid, doc, qs, sol in random_exercise(7, seed):
            kinds = {q["kind"]: q["id"] for q in qs}
            if "collapse_factor" in kinds and sol.check.indeterminacy == 1:
                p = sol.plastic
                if p["collapse_lambda"] > 1.05 * p["first_yield_lambda"]:
                    g = ex.grade_problem(sol, qs, {kinds["collapse_factor"]: p["first_yield_lambda"]})
                    assert "first yield" in g[kinds["collapse_factor"]]["feedback"]
                    later = p["order"][-1][0]
                    if later not in p["order"][0]:
                        g = ex.grade_problem(sol, qs, {kinds["first_yield"]: later})
                        assert "yields later" in g[kinds["first_yield"]]["feedback"]
                    return
    pytest.fail("no degree-1 problem with a collapse question in 29 seeds")


def test_lecturer_scene_command(tmp_path):
    d = tmp_path / "pratt"
    assert main(["exercise", "pratt_bridge", "-o", str(d)]) == 0        # a shipped scene's short name
    assert (d / "p1.yaml").read_bytes() == open(PRATT, "rb").read()
    doc = json.loads((d / "exercise.json").read_text())
    assert doc["seed"] is None and doc["problems"][0]["scene"] == "p1.yaml"


# ------------------------------------------------------------------------ the window's predict mode
class FakeGui:
    """The imgui calls of a panel, headless: checkboxes and sliders answer what the test sets."""

    def __init__(self, checks=None, sliders=None):
        self.checks, self.sliders, self.lines = dict(checks or {}), dict(sliders or {}), []

    def checkbox(self, label, value):
        return self.checks.get(label, value)

    def slider_float(self, label, value, lo, hi):
        self.lines.append(f"slider {label} {lo:g}..{hi:g}")
        return self.sliders.get(label, value)

    def text(self, line, color=None):
        self.lines.append(line)

    def button(self, label):
        return False


def _two_bar_app():
    from engine.session.commands import Session
    from engine.model.model import build_model
    from render.animation import make_view
    from render.window import ViewerApp
    from tools.cli_helpers import load
    scene = load(os.path.join(ROOT, "scenes", "two_bar.yaml"))
    m = build_model(scene)
    return ViewerApp(Session(m, requested_effects=scene.effects), make_view(scene, m, None, (870, 720)),
                     scene.name, size=(1280, 720))


@pytest.mark.parametrize("predicted, right, words", [(-7.07, True, ""), (7.07, False, "sign: AC is in compression")])
def test_predict_mode_grades_once_at_rest(predicted, right, words):
    """Two-bar truss, P = 10 kN: each bar carries P/(2 sin 45°) = 7.07 kN in compression. The
    prediction is set while paused at t = 0, locked once running, graded at rest with the
    worked step (joint C)."""
    from render.window.predict import SLIDER_LABEL, predict_panel
    app = _two_bar_app()
    s = app.s
    on = {"predict its force before running": True}
    gui = FakeGui(on, {SLIDER_LABEL: predicted})
    predict_panel(gui, app, 0)                       # turn it on: the slider, value 0
    predict_panel(gui, app, 0)                       # the slider moved to the prediction
    p = app.prediction
    assert p.rod == 0 and p.value_kn == pytest.approx(predicted)
    assert any(line.startswith(f"slider {SLIDER_LABEL} -20..20") for line in gui.lines)   # 2 × 7.07 → 20
    s.running = True
    gui = FakeGui(on, {SLIDER_LABEL: 99.0})           # running: the slider is gone, nothing changes
    predict_panel(gui, app, 0)
    assert p.value_kn == pytest.approx(predicted) and p.result is None
    for _ in range(60):                              # 3 s of simulated time (at rest after ~0.5 s)
        app.mon.advance(0.05)
        predict_panel(FakeGui(on), app, 0)
    r = p.result
    assert r is not None and r["correct"] is right
    assert r["engine"] == pytest.approx(-10 / (2 * math.sin(math.pi / 4)), rel=1e-3)
    assert r["exact"] == pytest.approx(-10 / (2 * math.sin(math.pi / 4)), rel=1e-12)
    assert r["feedback"].startswith(words)
    assert r["lines"][0] == "worked step (joints):" and any("Joint C" in ln for ln in r["lines"])
    gui = FakeGui(on)
    predict_panel(gui, app, 0)
    assert any(("right" if right else "wrong") in ln for ln in gui.lines)
    assert s.log[-1][0] == "prediction"


def test_check_refuses_to_write_over_its_inputs(sheet, tmp_path, capsys):
    a = tmp_path / "a.yaml"
    a.write_text("p1: {q1: 0}\n")
    assert main(["exercise", "check", str(sheet / "exercise.json"), str(a), "-o", str(a)]) == 2
    assert "is an input of the check" in capsys.readouterr().err
    assert a.read_text() == "p1: {q1: 0}\n"


def test_a_shorter_sheet_leaves_no_stale_pages(tmp_path):
    d = tmp_path / "ex"
    assert main(["exercise", "--random", "2", "--seed", "3", "-o", str(d)]) == 0
    (d / "sheet-7.png").write_bytes(b"old")
    assert main(["exercise", "--random", "2", "--seed", "3", "-o", str(d)]) == 0
    assert sorted(f for f in os.listdir(d) if f.startswith("sheet")) == [
        "sheet-1.png", "sheet-2.png", "sheet.pdf", "sheet.png"]


def test_a_lone_zero_force_question_takes_its_floor_from_the_whole_truss(pratt):
    """Only L2U2 (0 kN) asked of its kind: 1% of the largest rod force of the truss
    (U3L4, 26.16 kN) is the tolerance."""
    sol, qs = pratt
    q = [next(q for q in qs if q.get("rod") == "L2U2")]
    assert ex.grade_problem(sol, q, {q[0]["id"]: 0.25})[q[0]["id"]]["correct"]
    assert not ex.grade_problem(sol, q, {q[0]["id"]: 0.27})[q[0]["id"]]["correct"]


def test_a_one_problem_sheet_always_asks_a_rod_by_the_method_of_sections():
    for seed in range(20):
        (pid, doc, qs, sol), = random_exercise(1, seed)
        assert sol.check.indeterminacy == 0 and sol.check.stable
        q = next(q for q in qs if q.get("method") == "sections")
        w = worked_rod(sol, q["rod"], "sections")
        n = len(set(sol.model.rod_nodes.ravel().tolist()))
        assert w.method == "sections" and 1 < len(w.part) < n - 1     # a cut, not one joint
