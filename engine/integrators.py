"""Time integrators, chosen by name (STYLE §2). Each is a record of two stages around the force
evaluation; `forces_after_drift` says whether forces are evaluated on the moved positions
(velocity Verlet) or on the positions at the start of the step.

  taylor2 — the paper's eq. 1 as published: x += v·dt + a·dt²/2, v += a·dt, a at step n. Gains
            energy on an undamped oscillator: amplitude × √(1 + (ω dt)²/2) per step.
  verlet  — velocity Verlet (kick–drift–kick): x as eq. 1, v += (a_n + a_{n+1})·dt/2. Second
            order, symplectic, stable for ω dt < 2. Damping is evaluated at the half-step velocity.
  euler   — symplectic (semi-implicit) Euler: v += a·dt, then x += v·dt. First order, stable for
            ω dt < 2, the cheap baseline.
"""
from collections import namedtuple

import taichi as ti

Integrator = namedtuple("Integrator", "name pre post forces_after_drift order particle")


@ti.func
def _save_prev(sim, i):
    if ti.static(sim.has_collisions):
        sim.x_prev[i] = sim.x[i]


@ti.func
def no_stage(sim, dt):
    pass


@ti.func
def verlet_kick_drift(sim, dt):
    for i in range(sim.n_particles[None]):
        sim.v[i] += 0.5 * dt * sim.a[i]
        _save_prev(sim, i)
        sim.x[i] += dt * sim.v[i]
        sim.start_particle(i)


@ti.func
def verlet_kick(sim, dt):
    """The closing half kick as its own pass. The engine runs it inside the supports (or gather)
    loop instead (`Simulation.kick_in_forces`); this is the reference form."""
    for i in range(sim.n_particles[None]):
        sim.v[i] += 0.5 * dt * sim.a[i]


@ti.func
def euler_particle(sim, i, dt):
    sim.v[i] += dt * sim.a[i]
    _save_prev(sim, i)
    sim.x[i] += dt * sim.v[i]


@ti.func
def taylor2_particle(sim, i, dt):
    _save_prev(sim, i)
    sim.x[i] += dt * sim.v[i] + 0.5 * dt * dt * sim.a[i]   # eq. 1
    sim.v[i] += dt * sim.a[i]


@ti.func
def euler_update(sim, dt):
    """As its own pass (a scene with no forces); otherwise `euler_particle` runs in the supports
    (or gather) loop, right after the particle's acceleration is known."""
    for i in range(sim.n_particles[None]):
        euler_particle(sim, i, dt)


@ti.func
def taylor2_update(sim, dt):
    for i in range(sim.n_particles[None]):
        taylor2_particle(sim, i, dt)


INTEGRATORS = {
    "verlet": Integrator("verlet", verlet_kick_drift, verlet_kick, True, 2, None),
    "euler": Integrator("euler", no_stage, euler_update, False, 1, euler_particle),
    "taylor2": Integrator("taylor2", no_stage, taylor2_update, False, 2, taylor2_particle),
}
