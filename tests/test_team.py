"""The team launch (engine/core/team.py): the gather layout's steps in one launch on two worker
threads that meet at barriers. What it must keep: the per-step gather's results (the same bits for
Verlet and euler; round-off for taylor2, whose update the compiler contracts differently in the
two kernels), the same bits however the run is chunked and whatever the team's size, and a team
that forms when the launch is long enough (else worker 0 runs alone: the same bits again)."""
import hashlib
import os
import tempfile

import numpy as np
import pytest

from engine.core import team
from engine.core.plan import choose_plan
from engine.core.simulation import Simulation
from engine.model.effects import infer_effects
from engine.run.stability import auto_dt
from tools.bench_common import lattice_model

NX = 18          # 1,008 rods, 361 particles: a team of 2 at the default threads
LONG = 4000      # steps: 4000 × 1,369 elements ≥ team.WORK, the team forms


@pytest.fixture(scope="module")
def lattice():
    scene, model, _ = lattice_model(NX, NX, tempfile.mkdtemp(), load=0.1, fy=2.0e2, damping=2.0e3)
    eff = infer_effects(model)
    assert {"rods", "loads", "plasticity", "damping"} <= eff
    return model, eff, auto_dt(model, eff, 1.0)


def digest(sim):
    s = sim.get_state()
    a = sim.d.st.a.to_numpy()[:sim.model.n_particles]
    return hashlib.sha256(s.x.tobytes() + s.v.tobytes() + s.eps_p.tobytes() + a.tobytes()).hexdigest()


def stepped(lattice, integrator, chunks, team_size=None):
    model, eff, dt = lattice
    sim = Simulation(model, eff, integrator, dt=dt, layout="gather", team=team_size)
    for n in chunks:
        sim.advance(n)
    return sim


def test_auto_takes_a_team_where_nothing_runs_between_the_passes(lattice):
    model, eff, _ = lattice
    P = choose_plan(model, eff)
    assert P.layout == "gather" and P.team == 2 and not P.merge_opening
    assert choose_plan(model, eff, stop_equilibrium=True).team == 0        # the residual check
    assert choose_plan(model, eff, static=True).team == 0                  # kinetic damping
    assert choose_plan(model, eff, layout="fused").team == 0
    assert choose_plan(model, eff, team=0).layout == "fused"               # no team: as before
    from tests.conftest import load
    from engine.model.model import build_model
    small = build_model(load("two_bar.yaml"))
    assert choose_plan(small, infer_effects(small)).layout == "fused"      # lecture scenes stay serial


@pytest.mark.parametrize("integrator", ["verlet", "taylor2", "euler"])
def test_team_is_the_gather_and_does_not_depend_on_the_chunking(lattice, integrator):
    formed = stepped(lattice, integrator, [LONG])
    assert formed.plan.team == 2
    # 4 launches of 1,000 steps: each below team.WORK, worker 0 alone
    alone = stepped(lattice, integrator, [LONG // 4] * 4)
    odd = stepped(lattice, integrator, [1, LONG - 7, 6])
    assert digest(formed) == digest(alone) == digest(odd)
    assert np.any(formed.get_state().eps_p != 0), "the lattice must yield somewhere"
    per_step = stepped(lattice, integrator, [LONG], team_size=0)
    assert per_step.plan.team == 0 and per_step.plan.layout == "gather"
    if integrator == "taylor2":
        # round-off, on the scale of another summation order's: the serial fused layout's
        model, eff, dt = lattice
        fused = Simulation(model, eff, integrator, dt=dt, layout="fused")
        fused.advance(LONG)
        a, b, c = formed.get_state(), per_step.get_state(), fused.get_state()
        for q in ("x", "v"):
            gap, scale = np.abs(getattr(a, q) - getattr(b, q)).max(), np.abs(getattr(c, q) - getattr(b, q)).max()
            assert 0 < scale < 1e-6 * np.abs(getattr(b, q)).max() and gap <= 10 * scale, (q, gap, scale)
    else:
        assert digest(formed) == digest(per_step)


def test_the_bits_do_not_depend_on_the_team_size(lattice):
    two = stepped(lattice, "verlet", [LONG], team_size=2)
    three = stepped(lattice, "verlet", [LONG], team_size=3)   # 3 workers on 2 threads: alone or a team
    assert digest(two) == digest(three)


def test_a_long_launch_forms_the_team(lattice):
    """At least one of three long launches forms the team (a busy machine may delay a thread past
    the join's patience, then worker 0 runs alone and the launch is slower, not wrong)."""
    sim = stepped(lattice, "euler", [10])
    states = []
    for _ in range(3):
        sim.advance(LONG)
        states.append(int(sim.d.ctl.team_state[0]))
    assert team.FORMED in states, states
