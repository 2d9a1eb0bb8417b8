"""Statics in both modes against the direct-stiffness solver, on seeded random trusses.

Each truss (tests/trusses.py: Warren, Pratt, Howe, X-braced, cantilevers, node clouds;
determinate and not; pins and rollers; EA 1e5–1e9 N; up to 33 rods; gravity on some, loads on
supports on some, yield limits never reached on some; tolerance 1e-6, 1e-8 or 1e-10) runs in
static mode (dynamic relaxation) and in dynamic mode with `stop: equilibrium`; both must end in
`equilibrium` with rod forces within 0.5% of max |N|, reactions within 0.5% of the total load and
displacements within 1% of the largest, against `engine/analysis/statics.py` with the physical
self-weight (lumped mass × g). Strains are 3e-6–3e-5, so the geometric nonlinearity the engine
has and the linear solver has not stays well inside those bounds (measured: ≤ 4e-4 of max |N|).

Simulations are compiled once per (mode, effects) and reused (`make_simulation(..., reuse=)`):
every scene requests the same effects (gravity at g = 0 where it has none; plasticity with
infinite limits where it has none), so the whole file compiles two simulations.
"""
import json

import numpy as np
import pytest

from engine.run import relaxation
from engine.analysis import statics
from engine.model.model import build_model
from engine.run.runner import make_simulation, run, settings_for
from engine.model.scene import parse_scene
from trusses import random_truss

EFFECTS = ["rods", "loads", "gravity", "plasticity", "damping"]   # static mode drops damping
CAPACITY = {"particles": 40, "rods": 40, "loads": 8, "schedule": 1}
N_CASES = 16
_SIMS = {}


def solve(doc, probes=()):
    scene = parse_scene(doc)
    model = build_model(scene)
    st = settings_for(scene, model)
    key = (st.mode, st.effects)
    sim = make_simulation(model, st, capacity=CAPACITY, reuse=_SIMS.get(key))
    _SIMS[key] = sim
    return model, st, run(sim, st, probes=probes, history_every=scene.history_every)


def errors(model, out):
    exact = statics.solve(model)          # loads + lumped mass × g
    N = out.derived["rod_force"]
    R = np.where(model.support, out.derived["reaction"], 0.0)
    u = out.state.x - model.x0
    total = np.abs(model.external_force(np.inf)).sum()
    return (np.abs(N - exact["N"]).max() / np.abs(exact["N"]).max(),
            np.abs(R - exact["reaction"]).max() / total,
            np.abs(u - exact["u"]).max() / np.abs(exact["u"]).max())


def cases():
    return [random_truss(np.random.default_rng([18, k]), effects=EFFECTS) for k in range(N_CASES)]


CASES = cases()


def test_the_draw_covers_the_kinds():
    what = " ".join(w for _, w in CASES)
    for word in ("warren", "pratt", "howe", "xbraced", "cantilever", "cloud", "gravity True",
                 "gravity False", "yield True", "yield False", "tol 1e-10", "['y']"):
        assert word in what, word
    assert sum(len(d["rods"]) for d, _ in CASES) / len(CASES) > 10
    on_support = [d for d, _ in CASES
                  if {ld["node"] for ld in d["loads"]} & {p["id"] for p in d["particles"] if "support" in p}]
    assert len(on_support) >= 3


@pytest.mark.parametrize("mode", ["static", "dynamic"])
def test_random_trusses_match_direct_stiffness(mode):
    bad = []
    for doc, what in CASES:
        doc = json.loads(json.dumps(doc))
        doc["simulation"]["mode"] = mode
        model, st, out = solve(doc)
        eN, eR, eu = errors(model, out)
        ok = (out.status == "equilibrium" and eN < 5e-3 and eR < 5e-3 and eu < 1e-2
              and not out.state.eps_p.any())
        if not ok:
            bad.append(f"{what}: {out.status} ({out.message[:60]}) steps {out.steps}, "
                       f"N {eN:.2g}, R {eR:.2g}, u {eu:.2g}, plastic {np.count_nonzero(out.state.eps_p)}")
    assert not bad, f"{len(bad)}/{len(CASES)} {mode} runs off the direct-stiffness solution:\n" + "\n".join(bad)


def test_tight_tolerance_on_yielding_trusses_in_static_mode():
    """Tolerance 1e-10, yield limits (so 100 load increments), no gravity: every increment must
    reach its own threshold (tolerance × that increment's load, not below the round-off floor).
    The old floor, 1.5·eps·|x|·max EA/L0, sat under the relaxation's limit cycle (measured up to
    2× under it): the first increment never converged and 1% of the load came back `completed`."""
    bad = []
    for k in range(6):
        doc, what = random_truss(np.random.default_rng([18, 100 + k]), gravity=False, yields=True,
                                 tolerance=1e-10, effects=EFFECTS)
        model, st, out = solve(doc)
        eN, eR, eu = errors(model, out)
        if not (out.status == "equilibrium" and eN < 5e-3 and eR < 5e-3 and eu < 1e-2):
            bad.append(f"{what}: {out.status} ({out.message[:60]}), N {eN:.2g}, R {eR:.2g}, u {eu:.2g}")
    assert not bad, "\n".join(bad)


def _shifted(doc, dx):
    d = json.loads(json.dumps(doc))
    for p in d["particles"]:
        p["pos"][0] += dx
    return d


@pytest.mark.parametrize("mode", ["static", "dynamic"])
def test_translation_does_not_change_the_answer(mode):
    """The same truss 1e2 and 1e4 m along x: same displacements, forces, status and steps (to
    round-off).
    With absolute positions, 1e4 m left one ulp (1.8e-12 m) against displacements of ~1e-5 m
    and steps of far less: the residual froze."""
    for doc, what in (CASES[1], CASES[5]):
        doc = json.loads(json.dumps(doc))
        doc["simulation"].update(mode=mode, tolerance=1e-8)
        runs = [solve(_shifted(doc, dx)) for dx in (0.0, 1e2, 1e4)]
        m0, _, ref = runs[0]
        u_ref = ref.state.x - m0.x0
        for m, st, out in runs[1:]:
            assert out.status == ref.status == "equilibrium", what
            if mode == "dynamic":
                assert out.steps == ref.steps, what
            else:
                # kinetic damping's reset (the kinetic energy fell) is a yes/no decision: round-off
                # (x0 + 1e2 is itself rounded, to 1.4e-14 m) moves a reset by a step now and then,
                # and the relaxation goes on along another path to the same threshold. Measured:
                # 49140 / 49156 / 49074 and 31716 / 31725 / 31756 iterations.
                assert out.steps == pytest.approx(ref.steps, rel=1e-2), what
            u = out.state.x - m.x0      # x − x0 in metres at 1e4 m: round-off of 1e4·eps ≈ 2e-12 m
            assert np.abs(u - u_ref).max() <= 1e-6 * np.abs(u_ref).max() + 4e-12, what
            assert out.derived["rod_force"] == pytest.approx(ref.derived["rod_force"], rel=1e-6,
                                                             abs=1e-6 * np.abs(ref.derived["rod_force"]).max())


@pytest.mark.parametrize("mode", ["static", "dynamic"])
def test_tolerance_below_the_floor_is_warned_with_the_floor(mode):
    doc = json.loads(json.dumps(CASES[2][0]))
    doc["simulation"].update(mode=mode, tolerance=1e-15)
    scene = parse_scene(doc)
    early = settings_for(scene, build_model(scene)).warnings     # at the start: `fpm run` prints these
    model, st, out = solve(doc)
    w = [x for x in st.warnings if "round-off floor" in x]
    assert early == st.warnings
    assert len(w) == 1 and "N" in w[0]
    floor = float(w[0].split("round-off floor ")[1].split(" N")[0])
    scale = model.load_scale()
    assert floor > 1e-15 * scale
    assert out.status == "equilibrium"
    assert errors(model, out)[0] < 5e-3


def test_static_history_has_one_row_per_increment():
    doc = json.loads(json.dumps(CASES[0][0]))
    doc["history"] = {"every": 10, "probes": [{"rod": "r0", "quantity": "force"},
                                              {"node": "n1", "quantity": "displacement"}]}
    scene = parse_scene(doc)
    model, st, out = solve(doc, probes=scene.probes)
    n = relaxation.INCREMENTS
    assert out.history_header[:2] == ["load_factor", "r0.force"]
    lam = np.array([r[0] for r in out.history])
    assert lam == pytest.approx(np.arange(n + 1) / n)
    # linear and elastic: each row is λ times the final answer (gravity is scaled with λ too)
    F = np.array([r[1] for r in out.history])
    assert F[-1] == pytest.approx(out.derived["rod_force"][0])
    assert F == pytest.approx(lam * F[-1], abs=2e-3 * np.abs(out.derived["rod_force"]).max())


def test_unconverged_relaxation_is_an_error_without_a_result(monkeypatch, tmp_path, capsys):
    """An increment that does not reach its threshold is not reported as an answer: `fpm run`
    exits 1 with one line and writes nothing."""
    import yaml
    from tools import cli
    doc = json.loads(json.dumps(CASES[0][0]))
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(doc))
    monkeypatch.setattr(relaxation, "MAX_STEPS", 300)
    from engine.run import runner  # the command's simulation from the cache (no compile)
    make = runner.make_simulation
    monkeypatch.setattr(runner, "make_simulation", lambda model, st: make(
        model, st, capacity=CAPACITY, reuse=_SIMS.get((st.mode, st.effects))))
    out = tmp_path / "r.json"
    assert cli.main(["run", str(path), "-o", str(out), "--history", str(tmp_path / "h.csv")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did not converge" in err[0] and "load factor" in err[0]
    assert not out.exists() and not (tmp_path / "h.csv").exists()


def test_static_mechanism_is_diverged():
    """A structure free to move under its load runs away in the relaxation: diverged, not a hang."""
    doc = json.loads(json.dumps(CASES[0][0]))
    doc["simulation"]["mode"] = "static"
    for p in doc["particles"]:
        if "support" in p:
            p["support"] = ["y"]          # nothing holds it along x
    doc["loads"].append({"node": doc["particles"][-1]["id"], "force": [1e3, 0.0]})
    model, st, out = solve(doc)
    assert out.status == "diverged" and "mechanism" in out.message
    assert np.isfinite(out.state.x).all()
