"""The hyperstatic-square lesson: the dynamic run against the event-to-event solution."""
import numpy as np
import pytest

from engine.analysis.collapse import event_to_event, residual_forces
from engine.model.model import build_model
from tests.conftest import load, simulate


@pytest.fixture(scope="module")
def lesson():
    scene = load("hyperstatic_lesson.yaml")
    m, st, out = simulate(scene)
    return m, out


def test_event_to_event_values():
    m = build_model(load("hyperstatic_square.yaml"))
    r = event_to_event(m)
    assert r["order"] == [["CD"], ["AC", "BD"]] and r["mechanism"]
    # first yield: CD carries 0.8958·P elastically (direct stiffness), 215 kN / 0.8958
    assert r["first_yield_lambda"] * 260e3 == pytest.approx(239.836e3, rel=1e-5)


def test_yield_order_and_loads_from_the_dynamic_run(lesson):
    m, out = lesson
    e2e = event_to_event(build_model(load("hyperstatic_lesson.yaml")))
    P = 450e3
    hist = np.array(out.history)
    t = hist[:, 0]
    load_at = lambda k: P * min(t[k] / 30.0, 1.0)
    first = {name: np.flatnonzero(hist[:, col] != 0) for name, col in (("CD", 3), ("AC", 4), ("BD", 5))}
    k_cd = first["CD"][0]
    # AC and BD reach their limits together in the exact (small-displacement) solution; once
    # one of them yields beside CD the square is a mechanism, so the other may never yield
    k_diag = min(v[0] for n, v in first.items() if n != "CD" and len(v))
    assert k_cd < k_diag                                       # CD first, then the diagonals
    assert load_at(k_cd) == pytest.approx(e2e["first_yield_lambda"] * P, rel=1e-2)
    assert load_at(k_diag) == pytest.approx(e2e["collapse_lambda"] * P, rel=1e-2)
    # and then it is a mechanism: the run ends `collapsed` (docs/numerics.md), naming CD, then the diagonal,
    # once the displacement passes 10% of the 1.5 m square, after the collapse load (24.47 s)
    assert out.status == "collapsed"
    first_diag = min(("AC", "BD"), key=lambda n: first[n][0] if len(first[n]) else 1 << 30)
    assert f"rods CD, then {first_diag}" in out.message
    t_c = float(out.message.split("t = ")[1].split(" s")[0])
    assert e2e["collapse_lambda"] * 30.0 < t_c < 26.0 and t_c == pytest.approx(out.time, abs=0.01)
    disp = np.hypot(*(out.state.x - m.x0).T).max()
    assert 0.15 < disp < 0.3


def test_residual_forces_after_unloading():
    """Load past first yield (to 1.2 × 260 kN) and back to zero: self-equilibrated, nonzero
    residual forces, equal to the exact N(λmax) − λmax·N_elastic."""
    scene = load("hyperstatic_square.yaml")
    m = build_model(scene)
    sched_t, sched_f = np.array([0.0, 3.0, 6.0, 9.0]), np.array([0.0, 1.2, 0.0, 0.0])
    m = m.with_changes(load_ramp=np.zeros(1), load_sched_start=np.zeros(1, np.int32),
                       load_sched_len=np.array([4], np.int32), sched_t=sched_t, sched_f=sched_f)
    m2, st, out = simulate(scene, model=m, duration=9.0)
    exact = residual_forces(m, 1.2)
    got = out.derived["rod_force"]
    assert np.abs(exact).max() > 50e3                           # truly nonzero
    assert np.abs(got - exact).max() <= 1e-2 * np.abs(exact).max()
    R = out.derived["reaction"][m.support]
    assert np.abs(R).max() <= 1e-3 * 260e3                       # self-equilibrated: no reactions


def test_yield_order_line_reads_as_text():
    # it printed "exact yield order [['CD'], ['AC', 'BD']] at …" and "[] at ;" for no yield
    from tools.lesson_cmd import yield_order_text
    assert yield_order_text([["CD"], ["AC", "BD"]], [239.8e3, 367.0e3]) == \
        "exact yield order: CD at 239.8 kN, then AC + BD at 367.0 kN"
    assert yield_order_text([], []) == "no rod yields in the exact solution"
