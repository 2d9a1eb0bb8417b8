"""Static mode (`simulation.mode: static`): dynamic relaxation to the static equilibrium.

Fictitious masses from the stiffness make every node equally fast: with a pseudo time step of
1, m_i = 2·S_i / OMEGA_DT² (S_i = Σ EA/L0 at node i) keeps the Gershgorin bound ω_i·dt ≤ 1.0
(measured: 1.0 needs 6× fewer iterations than 1.8 on the Pratt bridge, 275 against 1708).
Gravity acts on the PHYSICAL mass (the model keeps it as `body_mass`; the engine's
`weight` field holds m·g), whatever mass the integrator uses.
Kinetic damping replaces viscous damping: at every peak of the total kinetic energy all
velocities are set to zero. Elastic–perfectly-plastic answers depend on the load path, so a
scene with yield limits is loaded in INCREMENTS equal steps of the load factor λ, each relaxed
to equilibrium before the next, each to its own threshold: tolerance × the load scale at λ
(never below the round-off floor). Loads act at their final value (ramps/schedules at their
end), so `time` stays at the time the last load change ends.

Each relaxation (each load increment) starts from a linear predictor (`LinearPredictor`): modified
Newton iterations x ← x + K0⁻¹ r(x) with the linear stiffness K0 of the initial geometry,
factorised once (sparse), r the engine's own residual at x. Kinetic damping then needs only
to take what the geometric nonlinearity leaves (and to hold 20 steps below the threshold): the
relaxation's steps no longer grow with the structure's ω_max/ω_min (docs/numerics.md). Each
predictor iteration (one force evaluation) counts as a step.

A relaxation that stops short of its load (an increment that does not reach its threshold
within MAX_STEPS iterations) raises `NotConverged`: there is no partial answer (`fpm run`: exit
1, one line, no result file). One that runs away (non-finite, a rod strained beyond the runner's
bound, or a particle moved over RUNAWAY × the structure's size: a mechanism) is `diverged`.
"""

import numpy as np

INCREMENTS = 100
OMEGA_DT = 1.0
MAX_STEPS = 2_000_000     # relaxation iterations for the whole load path
RUNAWAY = 10.0            # a displacement over 10× the structure's size: a mechanism (diverged)
PREDICT_MAX_DOF = 200_000  # free components up to which the linear predictor is factorised
PREDICT_ITERATIONS = 12    # modified Newton iterations at most (each: one force evaluation)


class NotConverged(RuntimeError):
    """The relaxation did not reach equilibrium at some load increment: no answer to report."""


def relaxation_model(model):
    """The model the relaxation integrates: fictitious masses, no viscous damping, the physical
    mass kept for gravity."""
    if getattr(model, "beams", None) is not None:      # frames: rotations too (engine/model/beams.py)
        from engine.analysis.frame_statics import relaxation_model as frame_relaxation
        return frame_relaxation(model)
    S = np.zeros(model.n_particles)
    k = model.EA / model.rest_length
    for e in (0, 1):
        np.add.at(S, model.rod_nodes[:, e], k)
    m = np.where(S > 0, 2.0 * S / OMEGA_DT ** 2, np.maximum(model.mass, 1.0))
    return model.with_changes(mass=m, damping=np.zeros(model.n_rods),
                              body_mass=model.mass if model.body_mass is None else model.body_mass)


def physical_model(model):
    """The model with its physical masses back (of a relaxation model; else itself)."""
    body = model.body_mass
    return model if body is None else model.with_changes(mass=body)


def increments(st):
    return INCREMENTS if "plasticity" in st.effects else 1


def increment_thresholds(model, st, floor):
    """Per increment k = 1..n: (λ_k, threshold_k) with threshold_k = max(tolerance × load scale at
    λ_k, floor). `model` is the physical one (its load scale counts the physical weight)."""
    n = increments(st)
    scale = model.load_scale()
    scale = scale if scale > 0 else 1.0
    return [(k / n, max(st.tolerance * scale * k / n, floor)) for k in range(1, n + 1)]


class LinearPredictor:
    """Modified Newton with the linear stiffness (see the module docstring). With plasticity each
    iteration's force evaluation runs the return map (K0 is stiffer than any tangent, so the
    iterates approach a load increment's answer from below, without overshoot in one
    dimension); kinetic damping then checks it. `None` from `make` where it does not apply: a
    mechanism (K0 singular), or a model too large to factorise."""

    def __init__(self, model, free, lu):
        self.model, self.free, self.lu = model, free, lu

    @classmethod
    def make(cls, model, st):
        if model.n_rods == 0:
            return None
        free = ~model.support.reshape(-1)
        if not free.any() or free.sum() > PREDICT_MAX_DOF:
            return None
        import scipy.sparse.linalg as spla
        from engine.analysis.stiffness_sparse import stiffness
        K = stiffness(model)[free][:, free].tocsc()
        try:
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("error")       # a singular factor warns: a mechanism
                lu = spla.splu(K)
        except (RuntimeError, Warning):
            return None
        return cls(model, free, lu)

    def relax(self, sim, threshold, size):
        """Iterate from sim's state until the residual is below half the threshold, it stops
        falling, or PREDICT_ITERATIONS; leaves the best state in sim. Returns (iterations, whether
        the residual ended below the threshold)."""
        n, dim = self.model.n_particles, self.model.x0.shape[1]
        sim.prime(again=True)          # forces and residual at the state (and the return map)
        best_r, best = sim.residual, sim.snapshot()
        done = 0
        for _ in range(PREDICT_ITERATIONS):
            if not best_r > 0.5 * threshold:
                break
            r = sim.d.out.f.to_numpy()[:n].astype(float).reshape(-1)[self.free]
            du = np.zeros(n * dim)
            du[self.free] = self.lu.solve(r)
            if not np.isfinite(du).all() or np.abs(du).max() > 0.1 * size:
                break
            sim.displace(du.reshape(n, dim))
            sim.prime(again=True)
            done += 1
            if not sim.residual < best_r:
                break
            best_r, best = sim.residual, sim.snapshot()
        sim.restore(best)
        return done, best_r <= 0.5 * threshold


def run_static(sim, st, plan, strain_bound, progress=None, on_increment=None):
    """Relax each load increment of `plan` [(λ, threshold)] to equilibrium. `on_increment(λ)`
    is called after each (history rows). Returns (status, message, steps); raises NotConverged."""
    steps = 0
    x0 = sim.model.x0
    size = float(np.ptp(x0, axis=0).max()) if len(x0) > 1 else 1.0
    t_end = sim.model.settle_time
    sim.t = t_end                      # loads at their final factor
    predictor = LinearPredictor.make(physical_model(sim.model), st)
    for k, (lam, threshold) in enumerate(plan, 1):
        sim.set_load_level(lam)
        sim.set_equilibrium_threshold(threshold)
        if predictor is not None:
            took, converged = predictor.relax(sim, threshold, size)
            steps += took
            sim.set_load_level(lam)    # (set_state restarted the counters)
            if converged and k < len(plan):
                # an intermediate increment the predictor solved: on to the next; the last one
                # is always held 20 steps below its threshold by the relaxation (the stop rule)
                if on_increment:
                    on_increment(lam)
                if progress:
                    progress(k / len(plan), sim.t)
                continue
        sim.prime(again=True)          # Verlet's first kick takes the accelerations under λ
        saved = sim.get_state()        # the last finite state, kept if this increment blows up
        chunk = 256
        while not sim.reached_equilibrium:
            took = sim.advance(chunk)
            steps += took
            sim.t = t_end              # pseudo-time does not move the load factors
            e = sim.measure()
            if not np.isfinite(e["kinetic"] + e["strain"]):
                sim.set_state(saved)
                return ("diverged", f"the relaxation became non-finite at load factor {lam:.4g} "
                        "(a mechanism?)", steps)
            if e["max_strain"] > strain_bound:
                return ("diverged", f"at load factor {lam:.4g} a rod's strain reached {e['max_strain']:.2g} "
                        f"(bound {strain_bound:g}): the structure is a mechanism under this load, or far "
                        "too soft", steps)
            if e["max_displacement"] > RUNAWAY * size:
                return ("diverged", f"at load factor {lam:.4g} a particle moved {e['max_displacement']:.3g} m, "
                        f"over {RUNAWAY:g}× the structure's size: a mechanism under this load", steps)
            if steps > MAX_STEPS:
                raise NotConverged(
                    f"static relaxation did not converge: increment {k}/{len(plan)} (load factor {lam:.4g}) "
                    f"did not stay below its threshold {threshold:.3g} N for 20 iterations (last residual "
                    f"{sim.residual:.3g} N) within {MAX_STEPS} iterations; no result (raise the "
                    "tolerance, or run mode: dynamic)")
            chunk = min(chunk * 2, 65536)
        if on_increment:
            on_increment(lam)
        if progress:
            progress(k / len(plan), sim.t)
    return "equilibrium", "", steps
