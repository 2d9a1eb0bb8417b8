"""The team launch: all the steps of one `advance()` in ONE kernel launch on the CPU, run by a team
of worker threads that share the two-pass gather's loops by fixed ranges and meet at a barrier
between them — the way a hand-written OpenMP step keeps its threads for a whole block
(tools/c_step.c). A launch per step costs more than the step itself below ~1e5 rods (the serial
fused layout avoids the launches but runs on one thread); the team does neither.

The work is the gather layout's, element for element (engine/core/stages.py, `rods_by ==
"store"`): the nodal loads into fext (worker 0), every ledger block of rods storing its end
forces (`forces.rods_store_block`), a barrier, every particle summing its rods and closing the
step (`forces.gather_particle`: Verlet also takes the next step's opening), a barrier. Worker w
takes the w-th of W equal runs of ledger blocks and of particles. The bits are those of the gather
layout launched step by step, whatever W (tests/test_team.py): each rod, particle and ledger
block is computed by the same code on the same values, in the same order within itself.

How the team forms, without trusting the thread pool: the launch is one parallel loop of W·SLOT
iterations, which Taichi's CPU backend hands out as W tasks of SLOT (codegen_cpu.cpp: tasks of at
least 512 iterations). The first iteration of each task joins the team (an atomic counter gives
its worker number). Worker 0 waits (PATIENCE spins) for the others; if they have not all come —
one thread in the pool, or the tasks run one after another — it closes the team and runs every
share itself (the same bits), and a task that joins late finds it closed and does nothing. So a
launch never waits for a thread that is not there. Once formed, the team waits only at the
barriers: a spin on an atomic counter (~0.12 µs a barrier on this 2-core host, measured), which
a busy machine slows (a worker the OS has parked keeps the other spinning) but never stops.

Only plans with nothing between the two passes take it (`Plan.team`, engine/core/plan.py): rods
by store, no contacts, walls, kinetic damping, equilibrium check or frames.
"""
import taichi as ti

from engine.core.kernels import forces

SLOT = 512            # launch-loop iterations per worker (one task each; see above)
PATIENCE = 1 << 22    # spins worker 0 waits for the team to form before running alone (~10 ms)
SLOW = 1 << 18        # spins at a barrier that count as a slow wait (~2 ms: the other worker parked),
SLOW_PER_ELEMENT = 8  # … or this many a particle + rod of a worker's share, if more (a phase of
                      # 1e6 rods lasts ~5 ms: its ordinary waits passed 2^18 spins, measured)
SCORE_ENDS = 256      # the slow-wait score that ends the team (score' = score − score/8 + 64 per
                      # slow wait: six barriers in a row with one, never a few scattered ones)
CLOSED = 1 << 24      # added to the join counter when worker 0 closes the team
WORK = 5_000_000      # (particles + rods) × steps of a launch from which the team forms (~20 ms of
                      # steps): a launch pays ~1–3 ms for the OS to put the woken threads on two
                      # cores (slow waits counted, measured here); a shorter one runs on worker 0
FORMED, ALONE = 2, 1  # ctl.team_state once worker 0 has decided (0 before)


@ti.func
def _read(cell: ti.template(), zero):
    """An atomic read of an i32 counter (`zero` is a run-time 0, so it is never folded into a
    plain load that the compiler could hoist out of a spin)."""
    return ti.atomic_add(cell[0], zero)


@ti.func
def _join(W: ti.template(), ctl: ti.template(), zero, alone):
    """This task's worker number, or −1 when it has nothing to do (the team was closed)."""
    w = ti.atomic_add(ctl.team_join[0], 1)
    if w == 0:
        spins = 0
        if alone != 0:
            spins = PATIENCE
        while _read(ctl.team_join, zero) < W and spins < PATIENCE:
            spins += 1
        state = FORMED
        if _read(ctl.team_join, zero) < W:
            if ti.atomic_add(ctl.team_join[0], CLOSED) < W:    # still short: close it
                state = ALONE
        ti.atomic_add(ctl.team_state[0], state)
    elif w < W:
        while _read(ctl.team_state, zero) == 0:      # worker 0 decides within PATIENCE spins
            pass
        if _read(ctl.team_state, zero) == ALONE:
            w = -1
    else:
        w = -1
    return w


@ti.func
def _barrier(W: ti.template(), ctl: ti.template(), k, zero, slow_spins):
    """The k-th barrier of this launch (from 1). Returns 1 if the team goes on past it, 0 if it
    ends here (worker 0 then takes every share; the others stop). The last worker to arrive
    decides, and publishes the decision with the release (the gate: 2k go on, 2k + 1 end), so
    every worker reads the same one; it ends the team when waits of SLOW spins come barrier
    after barrier (a worker the OS keeps parking: the machine is busy), by a score that forgets:
    a few scattered slow waits (the OS placing the woken threads as a launch starts, a timer)
    pass. A count per launch ended long launches (600 steps at 1e6 rods) on noise, measured."""
    if ti.atomic_add(ctl.team_bar[0], 1) == W * k - 1:
        slow = _read(ctl.team_slow, zero)
        ti.atomic_sub(ctl.team_slow[0], slow)
        score = _read(ctl.team_score, zero)
        new = score - score // 8 + 64 * slow
        ti.atomic_add(ctl.team_score[0], new - score)
        end = 0
        if new >= SCORE_ENDS:
            end = 1
        ti.atomic_add(ctl.team_gate[0], 2 + end)
    else:
        spins = 0
        while _read(ctl.team_gate, zero) < 2 * k:
            spins += 1
            if spins == slow_spins:
                ti.atomic_add(ctl.team_slow[0], 1)
    return ti.cast(_read(ctl.team_gate, zero) == 2 * k, ti.i32)


@ti.func
def _share(n, u, W: ti.template()):
    """[lo, hi) of n items for worker u of W."""
    return (n * u) // W, (n * (u + 1)) // W


@ti.func
def advance(P: ti.template(), d: ti.template(), gather_opt: ti.template(), nsub, t_base, k0, dt, alone_,
            zero):
    """nsub steps; step s starts at t_base + (k0 + s)·dt. `alone_` ≠ 0: worker 0 takes every
    share from the start (a launch too short to be worth forming the team; the same bits)."""
    W = ti.static(P.team)
    B = ti.static(P.ledger_block)
    d.ctl.team_join[0] = 0
    d.ctl.team_bar[0] = 0
    d.ctl.team_state[0] = 0
    d.ctl.team_gate[0] = 0
    d.ctl.team_slow[0] = 0
    d.ctl.team_score[0] = 0
    for k in range(W * SLOT):
        if k % SLOT == 0:
            w = _join(W, d.ctl, zero, alone_)
            if w >= 0:
                alone = ti.cast(_read(d.ctl.team_state, zero) == ALONE, ti.i32)
                u0, u1 = w, w + 1
                if alone:
                    u0, u1 = 0, W
                n, nb = d.ctl.n_particles[None], (d.ctl.n_rods[None] + B - 1) // B
                dtr = ti.cast(dt, P.real)
                slow_spins = ti.max(SLOW, SLOW_PER_ELEMENT * ((n + d.ctl.n_rods[None]) // W))
                k_bar = 0
                live = 1                     # 0: this worker has stopped (the team ended)
                # iteration s: step s − 1's rods and particles, then step s's opening (Verlet),
                # then a barrier. The opening is one loop at one place, after the particle pass
                # and apart from it, every step alike: merged into that pass in registers (as the
                # per-step gather merges it) the compiler's fast-math reassociation gave other
                # bits than an opening at a block's start, and results depended on the chunking
                for s in range(nsub + 1):
                    if live and s > 0:
                        t = t_base + (k0 + ti.cast(s - 1, ti.f64)) * dt
                        if ti.static(P.integrator.forces_after_opening):
                            t += dt
                        if ti.static(P.has_loads):
                            if w == 0:
                                forces.loads_into_fext(P, d, t, dt)
                        if ti.static(P.has_rods):
                            for u in range(u0, u1):
                                lo, hi = _share(nb, u, W)
                                for b in range(lo, hi):
                                    forces.rods_store_block(P, d, b, dt)
                        k_bar += 1
                        if not alone:
                            live, alone, u0, u1 = _after(W, d.ctl, k_bar, zero, w, u0, u1, slow_spins)
                        if live:
                            more = ti.cast(s < nsub, ti.i32)
                            for u in range(u0, u1):
                                lo, hi = _share(n, u, W)
                                for i in range(lo, hi):
                                    forces.gather_particle(P, d, i, dt, more, gather_opt)
                    if live and s < nsub:
                        if ti.static(P.integrator.forces_after_opening):
                            for u in range(u0, u1):
                                lo, hi = _share(n, u, W)
                                for i in range(lo, hi):
                                    # `open` on loaded values, stored by assignment: the
                                    # field form's `+=` is an atomic add inside the team's
                                    # parallel loop (a compare-and-swap loop for an f64;
                                    # measured: the whole step 1.6× slower)
                                    x, v = P.integrator.open(d.st.x[i], d.st.v[i], d.st.a[i], dtr)
                                    d.st.x[i] = x
                                    d.st.v[i] = v
                        k_bar += 1
                        if not alone:
                            live, alone, u0, u1 = _after(W, d.ctl, k_bar, zero, w, u0, u1, slow_spins)


@ti.func
def _after(W: ti.template(), ctl: ti.template(), k, zero, w, u0, u1, slow_spins):
    """Barrier k, then what this worker does next: (live, alone, u0, u1) — the team goes on
    (its own share), or it ended (worker 0 alone takes shares 0..W−1, the others stop)."""
    live, alone = 1, 0
    if _barrier(W, ctl, k, zero, slow_spins) == 0:
        alone = 1
        if w == 0:
            u0, u1 = 0, W
        else:
            live = 0
    return live, alone, u0, u1
