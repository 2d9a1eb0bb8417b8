"""Collapse as a status (docs/numerics.md): the watch's decision on hand-made states, and the CLI."""

import numpy as np

from engine.analysis.collapse import CollapseWatch
from engine.model.model import State, build_model
from tests.conftest import load, scene_path


class FakeSim:
    """What the watch reads from a simulation: the state, the rod forces, the time."""

    def __init__(self, model, x, eps_p, force, t=1.0):
        self.model, self.t, self.steps_taken = model, t, 0     # on the watch's grid
        self._state = State(x, np.zeros_like(x), eps_p, t)
        self._force = force

    def get_state(self):
        return self._state

    def plastic_strain(self):
        return self._state.eps_p

    def derived(self):
        return {"rod_force": self._force}


def measured(model, x):
    return {"max_displacement": float(np.hypot(*(x - model.x0).T).max())}


def square():
    return build_model(load("hyperstatic_square.yaml"))     # rods AB BC CD DA AC BD, Fy 215 kN


def test_rods_on_limits_leaving_a_mechanism_and_large_displacement_collapse():
    m = square()
    w = CollapseWatch(m, 10_000)
    eps = np.zeros(6)
    F = np.zeros(6)
    # CD yields first (small displacement): recorded, not a collapse
    eps[2], F[2] = 1e-3, 215e3
    x = m.x0.copy()
    x[2, 0] += 0.01
    assert not w.update(FakeSim(m, x, eps.copy(), F.copy()), measured(m, x))
    # then AC; C has moved 0.2 m > 10% of 1.5 m: without CD and AC the square is a mechanism
    eps[4], F[4] = 5e-4, 215e3
    x[2, 0] += 0.19
    assert w.update(FakeSim(m, x, eps.copy(), F.copy(), t=2.5), measured(m, x))
    assert w.message.startswith("collapse at t = 2.5 s: rods CD, then AC reached their limits")


def test_no_rod_on_a_limit_is_no_collapse():
    """A large displacement with every rod below its limit (an elastic snap-through) is not a
    collapse; nor is one rod on its limit when the rest still forms a stable structure."""
    m = square()
    w = CollapseWatch(m, 10_000)
    x = m.x0.copy()
    x[2, 0] += 0.5
    assert not w.update(FakeSim(m, x, np.zeros(6), np.full(6, 100e3)), measured(m, x))
    F = np.zeros(6)
    F[2] = 215e3                     # CD alone: the square less CD is determinate and stable
    assert not w.update(FakeSim(m, x, np.eye(6)[2] * 1e-3, F), measured(m, x))


def test_elastic_structures_are_never_watched():
    m = build_model(load("hard/von_mises_arch.yaml"))
    assert not CollapseWatch(m, 10_000).active


def test_von_mises_arch_with_unreached_yield_snaps_through_without_collapse():
    """The arch given yield limits it never reaches (so the watch is active): the apex snaps
    through by 0.2 m, 10% of the 2 m span, and the run completes — no rod on a limit."""
    from tests.conftest import simulate
    scene = load("hard/von_mises_arch.yaml")
    m = build_model(scene)
    # the ramp to 600 N in 20 s instead of 60 s: the limit load 381 N is passed at 12.7 s
    m = m.with_changes(yield_tension=np.full(2, 1e5), yield_compression=np.full(2, 1e5),
                       load_ramp=np.full(1, 20.0))
    m2, st, out = simulate(scene, model=m, duration=16.0)
    assert out.status == "completed" and out.state.x[2, 1] < -0.09


def test_lesson_renders_to_the_collapse(tmp_path, capsys):
    from tools import cli
    gif = tmp_path / "l.gif"
    assert cli.main(["render", scene_path("hyperstatic_lesson.yaml"), "-o", str(gif), "--frames", "12",
                     "--size", "320x200", "--no-labels"]) == 0
    assert gif.stat().st_size > 1000


def test_collapse_message_for_one_rod_in_the_singular():
    # "rods AC reached their limits" for one rod (a braced portal whose brace yields)
    from types import SimpleNamespace
    from engine.analysis.collapse import CollapseWatch
    w = SimpleNamespace(model=SimpleNamespace(rod_ids=["AD", "AC"]), order=[[1]], on_limit=[1],
                        collapse_time=1.894, size=4.0)
    msg = CollapseWatch.message.fget(w)
    assert msg.startswith("collapse at t = 1.894 s: rod AC reached its limit; without the rods on their limits (AC)")
