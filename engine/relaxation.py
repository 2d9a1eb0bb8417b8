"""Static mode (`simulation.mode: static`): dynamic relaxation to the static equilibrium.

Fictitious masses from the stiffness make every node equally fast: with a pseudo time step of
1, m_i = 2·S_i / OMEGA_DT² (S_i = Σ EA/L0 at node i) keeps the Gershgorin bound ω_i·dt ≤ 1.0
(measured: 1.0 needs 6× fewer iterations than 1.8 on the Pratt bridge, 275 against 1708).
Kinetic damping replaces viscous damping: at every peak of the total kinetic energy all
velocities are set to zero. Elastic–perfectly-plastic answers depend on the load path, so a
scene with yield limits is loaded in INCREMENTS equal steps of the load factor, each relaxed to
equilibrium before the next. Loads act at their final value (ramps/schedules at their end);
`time` in the result counts pseudo-seconds (one per iteration).
"""

import numpy as np

INCREMENTS = 100
OMEGA_DT = 1.0
MAX_STEPS = 2_000_000


def relaxation_model(model):
    S = np.zeros(model.n_particles)
    k = model.EA / model.rest_length
    for e in (0, 1):
        np.add.at(S, model.rod_nodes[:, e], k)
    m = np.where(S > 0, 2.0 * S / OMEGA_DT ** 2, np.maximum(model.mass, 1.0))
    return model.with_changes(mass=m, damping=np.zeros(model.n_rods))


def run_static(sim, st, progress=None):
    """Relax each load increment to equilibrium. Returns (status, message, steps)."""
    n_inc = INCREMENTS if "plasticity" in st.effects else 1
    steps = 0
    t_end = sim.model.settle_time
    sim.t = t_end                      # loads at their final factor
    for k in range(1, n_inc + 1):
        sim.load_level[None] = k / n_inc
        sim.eq_count[None] = 0
        sim.stop_flag[None] = 0
        sim.ke_prev[None] = 0.0
        chunk = 256
        while not sim.reached_equilibrium:
            took = sim.advance(chunk)
            steps += took
            sim.t = t_end              # pseudo-time does not move the load factors
            e = sim.measure()
            if not np.isfinite(e["kinetic"] + e["strain"]):
                return "diverged", "the relaxation became non-finite (a mechanism?)", steps
            if steps > MAX_STEPS:
                return "completed", f"no equilibrium after {MAX_STEPS} relaxation steps (a mechanism?)", steps
            chunk = min(chunk * 2, 65536)
        if progress:
            progress(k / n_inc, sim.t)
    return "equilibrium", "", steps
