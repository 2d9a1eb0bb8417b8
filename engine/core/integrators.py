"""Time integrators, chosen by name (STYLE §2). Each is one object with the two halves of a step
around the force evaluation, written per particle so that the step can run them inside the
loops it already has (the engine's stage list says where: engine/core/stages.py):

  opening(i)  before the forces (velocity Verlet: the half kick and the drift; the others: none)
  closing(i)  once particle i's acceleration is known (Verlet: the closing half kick; taylor2 and
              euler: the whole update of x and v)
  open/close  the same arithmetic on values held in registers (the two-pass gather's particle
              pass: one load and one store of x and v per particle)

  taylor2 — the paper's eq. 1 as published: x += v·dt + a·dt²/2, v += a·dt, a at step n. Gains
            energy on an undamped oscillator: amplitude × √(1 + (ω dt)²/2) per step.
  verlet  — velocity Verlet (kick–drift–kick): x as eq. 1, v += (a_n + a_{n+1})·dt/2. Second
            order, symplectic, stable for ω dt < 2. Damping is evaluated at the half-step velocity.
  euler   — symplectic (semi-implicit) Euler: v += a·dt, then x += v·dt. First order, stable for
            ω dt < 2, the cheap baseline.

Every kernel argument is explicit: P is the frozen plan (engine/core/plan.py), st the state fields
(x, v, a, x_prev), i the particle, dt the step. `opening_stage(P)` and `closing_stage(P)` declare
the halves as stages of the step: their names in `engine.passes` and the fields they read and
write (engine/core/access.py).
"""
import taichi as ti

from engine.core.access import stage


def _prev(P):
    return "st.x_prev" if P.has_collisions else ""


@ti.func
def _save_prev(P: ti.template(), st: ti.template(), i):
    """The position at the start of the step, for the contacts' line of centres at impact."""
    if ti.static(P.has_collisions):
        st.x_prev[i] = st.x[i]


@ti.data_oriented
class Verlet:
    name = "verlet"
    forces_after_opening = True    # forces at the drifted positions x_{n+1}
    closing_moves_x = False        # the closing half is a kick only

    def opening_stage(self, P):
        # the half kick takes a_n, the previous step's acceleration: carried on purpose
        return stage("kick_drift", reads="st.x st.v", carried="st.a", writes=f"st.x st.v {_prev(P)}")

    def closing_stage(self, P):
        return stage("kick", reads="st.v st.a", writes="st.v")

    @ti.func
    def open(self, x, v, a, dt):
        """The half kick and the drift, on values in registers: returns (x, v)."""
        v1 = v + 0.5 * dt * a
        return x + dt * v1, v1

    @ti.func
    def close(self, x, v, a, dt):
        return x, v + 0.5 * dt * a

    @ti.func
    def opening(self, P: ti.template(), st: ti.template(), i, dt):
        st.v[i] += 0.5 * dt * st.a[i]
        _save_prev(P, st, i)
        st.x[i] += dt * st.v[i]

    @ti.func
    def closing(self, P: ti.template(), st: ti.template(), i, dt):
        st.v[i] += 0.5 * dt * st.a[i]


@ti.data_oriented
class Taylor2:
    name = "taylor2"

    def closing_stage(self, P):
        return stage("integrate_taylor2", reads="st.x st.v st.a", writes=f"st.x st.v {_prev(P)}")
    forces_after_opening = False   # forces at the step's start, then the update
    closing_moves_x = True

    @ti.func
    def close(self, x, v, a, dt):
        return x + (dt * v + 0.5 * dt * dt * a), v + dt * a     # eq. 1

    @ti.func
    def opening(self, P: ti.template(), st: ti.template(), i, dt):
        pass

    @ti.func
    def closing(self, P: ti.template(), st: ti.template(), i, dt):
        _save_prev(P, st, i)
        st.x[i] += dt * st.v[i] + 0.5 * dt * dt * st.a[i]   # eq. 1
        st.v[i] += dt * st.a[i]


@ti.data_oriented
class Euler:
    name = "euler"

    def closing_stage(self, P):
        return stage("integrate_euler", reads="st.x st.v st.a", writes=f"st.x st.v {_prev(P)}")
    forces_after_opening = False
    closing_moves_x = True

    @ti.func
    def close(self, x, v, a, dt):
        v1 = v + dt * a
        return x + dt * v1, v1

    @ti.func
    def opening(self, P: ti.template(), st: ti.template(), i, dt):
        pass

    @ti.func
    def closing(self, P: ti.template(), st: ti.template(), i, dt):
        st.v[i] += dt * st.a[i]
        _save_prev(P, st, i)
        st.x[i] += dt * st.v[i]


# by the names the scene file takes (engine.model.scene.INTEGRATORS lists them for the loader and the CLI)
INTEGRATORS = {"verlet": Verlet(), "euler": Euler(), "taylor2": Taylor2()}
