"""Stable time step and divergence diagnosis (the paper's section 4, "Common errors").

Critical time step. For a lumped-mass truss the largest eigenfrequency ω_max² of M⁻¹K is bounded
by Gershgorin's theorem applied row by row to M^{-1/2} K M^{-1/2} (`_row_bound`); it never exceeds
the simple per-node bound ω_i² ≤ 2·S_i/m_i (S_i = Σ EA/L0 at node i), i.e. dt ≤ √(2 m_i/S_i), and
is exact for a rod–mass pair. Central differences / velocity Verlet / symplectic Euler are
stable for ω·dt < 2. Damping lowers the limit to (2/ω)(√(1+ξ²) − ξ), ξ = c/(2ω), with c the
same row bound of M⁻¹C.
`dt: auto` takes SAFETY × that bound, and for collision scenes also keeps v·dt below a fraction of
the smallest radius (no tunnelling).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine.run.result import rod_geometry

SAFETY = 0.5          # auto dt = SAFETY × the critical bound
TUNNEL_FRACTION = 0.2  # collision scenes: v_max · dt ≤ TUNNEL_FRACTION × r_min


@dataclass
class StableStep:
    dt: float          # critical bound [s] (inf when nothing limits it)
    particle: int      # index of the node that sets it (-1: none)
    rod: int           # stiffest rod at that node (-1: none)
    reason: str        # "rods" | "collisions" | "none"


def _row_bound(model, coef, x=None):
    """Gershgorin bound per free component (i, a) of M^{-1/2} A M^{-1/2}, A = Σ coef·[P, −P; −P, P]
    with P = e eᵀ: |A_ii(a,a)|/m_i + |A_ii(a,b)|·free/m_i + Σ_j (|A_ij(a,·)|·free_j)/√(m_i m_j).
    The node's own block is summed with signs first (opposite rods cancel), supported components
    are left out: for a single rod–mass pair the bound is exact. The rod directions e are those
    of the positions `x` (default: the initial ones). Returns (N, dim)."""
    n, dim = model.n_particles, model.x0.shape[1]
    i, j = model.rod_nodes[:, 0], model.rod_nodes[:, 1]
    x = model.x0 if x is None else x
    d = x[j] - x[i]
    e = d / np.sqrt((d ** 2).sum(axis=1))[:, None]
    P = e[:, :, None] * e[:, None, :]                       # (R, dim, dim)
    free = ~model.support
    m = np.where(model.mass > 0, model.mass, np.inf)
    Kii = np.zeros((n, dim, dim))
    np.add.at(Kii, i, coef[:, None, None] * P)
    np.add.at(Kii, j, coef[:, None, None] * P)
    rows = np.zeros((n, dim))
    for a in range(dim):
        others = [b for b in range(dim) if b != a]
        own = np.abs(Kii[:, a, a])
        for b in others:
            own = own + np.abs(Kii[:, a, b]) * free[:, b]
        rows[:, a] = own / m
        for p, q in ((i, j), (j, i)):
            off = np.abs(P[:, a, a]) * free[q, a]
            for b in others:
                off = off + np.abs(P[:, a, b]) * free[q, b]
            np.add.at(rows[:, a], p, coef * off / np.sqrt(m[p] * m[q]))
    return np.where(free, rows, 0.0)


def oscillator_limit(integrator, w2, c):
    """The stable step [s] of the damped oscillator u'' = −ω²u − c·u' (ω² = w2, c per unit mass)
    under each integrator's own amplification matrix G (one step maps (u, u') to G (u, u');
    stable while both eigenvalues of G lie in the unit circle: |det G| ≤ 1 and
    |tr G| ≤ 1 + det G). With w = ω dt, docs/numerics.md derives:
      verlet (damping at the half-step velocity) and symplectic euler (damping at v_n): the same
        G = [[1 − w², dt(1 − c dt)], [−ω² dt, 1 − c dt]]: det = 1 − c dt, and
        w² ≤ 4 − 2c dt gives dt ≤ (2/ω)(√(1 + ξ²) − ξ), ξ = c/(2ω);
      taylor2 (eq. 1, a at step n): G = [[1 − w²/2, dt − c dt²/2], [−ω² dt, 1 − c dt]]:
        det = 1 − c dt + w²/2 ≤ 1 needs dt ≤ 2c/ω², and the trace condition c dt ≤ 2: no step at
        all when c = 0 (the undamped oscillator gains energy at every dt).
    Arrays in, array out; inf where ω = 0 (nothing limits the step)."""
    w2, c = np.asarray(w2, float), np.asarray(c, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        omega = np.sqrt(w2)
        if integrator == "taylor2":
            dt = np.minimum(np.where(w2 > 0, 2.0 * c / w2, np.inf), np.where(c > 0, 2.0 / c, np.inf))
            return np.where(omega > 0, dt, np.inf)
        # ξ = c/(2ω) in the mass-normalised form (c already divided by m)
        xi = np.where(omega > 0, c / (2.0 * omega), 0.0)
        return np.where(omega > 0, (2.0 / omega) * (np.sqrt(1 + xi ** 2) - xi), np.inf)


def component_dt(model, effects=None, integrator="verlet", x=None):
    """The stable step per free component (N, dim) [s] (inf where no rod limits it): the damped
    rod–mass pair of each component (Gershgorin rows of M⁻¹K and M⁻¹C, `_row_bound`) under the
    integrator's amplification matrix (`oscillator_limit`), at the rod directions of `x`."""
    k = model.EA / model.rest_length
    with np.errstate(divide="ignore", invalid="ignore"):
        w2 = _row_bound(model, k, x)
        damp = model.damping if (effects is None or "damping" in effects) else np.zeros(model.n_rods)
        c = _row_bound(model, damp, x) if np.any(damp > 0) else np.zeros_like(w2)
    return oscillator_limit(integrator, w2, c)


def critical_dt(model, effects=None, integrator="verlet", x=None) -> StableStep:
    """The stability bound from rods (and damping) at the component with the smallest stable step
    (`component_dt`). dt = 0 (reason "undamped"): taylor2 with a component whose rods have no
    damping: no step makes it stable; the rod named is the stiffest undamped one there."""
    best = StableStep(math.inf, -1, -1, "none")
    if model.n_rods == 0 or (effects is not None and "rods" not in effects):
        return best
    if getattr(model, "beams", None) is not None:      # frames: bending and rotation as well
        # (the frames' bound is the central-difference one whatever the integrator)
        from engine.analysis.frame_statics import critical_dt as frame_dt
        dt, i, r = frame_dt(model, effects)
        return StableStep(dt, i, r, "rods") if math.isfinite(dt) else best
    dt = component_dt(model, effects, integrator, x)
    if not np.isfinite(dt).any():
        return best
    dim = dt.shape[1]
    flat = int(np.argmin(dt))
    i = flat // dim
    k = model.EA / model.rest_length
    at_i = np.flatnonzero((model.rod_nodes == i).any(axis=1))
    limit = float(dt.flat[flat])
    if limit <= 0:
        undamped = at_i[model.damping[at_i] <= 0] if effects is None or "damping" in effects else at_i
        at_i = undamped if len(undamped) else at_i
    r = int(at_i[np.argmax(k[at_i])]) if len(at_i) else -1
    return StableStep(limit, i, r, "rods" if limit > 0 else "undamped")


def rod_dt(model, effects, integrator, x, r) -> float:
    """The stable step [s] at rod r's end particles (the smallest over their free components)."""
    dt = component_dt(model, effects, integrator, x)
    return float(dt[model.rod_nodes[r]].min())


class NoStableStep(ValueError):
    """`dt: auto` for an integrator that no step makes stable on this model (taylor2, an undamped
    rod): the run is refused before it starts (str: one line naming the rod)."""


def collision_dt(model, duration) -> float:
    """v_max·dt ≤ TUNNEL_FRACTION·r_min, with v_max from the initial speeds and the fall height."""
    r = model.radius[model.radius > 0]
    if len(r) < 1:
        return math.inf
    v0 = float(np.sqrt((model.v0 ** 2).sum(axis=1)).max()) if model.n_particles else 0.0
    g = float(np.sqrt((np.asarray(model.gravity, float) ** 2).sum())) if len(model.gravity) > 2 \
        else float(np.hypot(*model.gravity))
    if model.walls and model.walls.get("box"):
        b = model.walls["box"]
        d = len(b) // 2
        h = max(b[d + k] - b[k] for k in reversed(range(d)))
    else:
        h = float(np.ptp(model.x0, axis=0).max()) if model.n_particles > 1 else 1.0
    vmax = math.sqrt(v0 ** 2 + 2 * g * h) if g > 0 else v0
    if vmax <= 0:
        return math.inf
    return TUNNEL_FRACTION * float(r.min()) / vmax


def auto_dt(model, effects, duration, integrator="verlet") -> float:
    """The `dt: auto` choice [s]: SAFETY × the integrator's stable step (and the contacts' step).
    Raises NoStableStep where none exists (taylor2 on an undamped rod), or where taylor2's bound
    is not worked out (the bending modes of beams)."""
    if integrator == "taylor2" and getattr(model, "beams", None) is not None:
        raise NoStableStep("integrator taylor2: its stable step for the bending modes of beams is not "
                           "worked out (it gains energy where verlet is stable); use integrator verlet "
                           "or euler for frames (docs/frames.md)")
    cs = critical_dt(model, effects, integrator)
    if cs.reason == "undamped":
        raise NoStableStep(no_step_message(model, cs))
    bound = cs.dt * SAFETY
    if "collisions" in effects or "walls" in effects:
        bound = min(bound, collision_dt(model, duration))
    if not math.isfinite(bound):
        bound = min(1e-3, duration / 100.0)
    return float(bound)


def no_step_message(model, cs) -> str:
    """Why taylor2 has no stable step on this model: the undamped rod named."""
    rod = model.rod_ids[cs.rod] if cs.rod >= 0 else "?"
    return (f"integrator taylor2 has no stable time step here: rod '{rod}' (at particle "
            f"'{model.particle_ids[cs.particle]}') is undamped, and taylor2 gains energy on an "
            "undamped rod at every dt (amplitude × √(1 + (ω dt)²/2) per step); give it damping, "
            "or use integrator verlet")


def dt_warning(model, effects, dt, duration=1.0, integrator="verlet") -> str | None:
    """A one-line warning when a fixed dt exceeds the integrator's stable limit (or lets particles
    tunnel, or the integrator has no stable step at all)."""
    cs = critical_dt(model, effects, integrator)
    if cs.reason == "undamped":
        return f"dt = {dt:.3g} s: " + no_step_message(model, cs)
    if "collisions" in effects:
        ct = collision_dt(model, duration)
        if dt > ct / TUNNEL_FRACTION * 0.5 and dt <= cs.dt:
            return (f"dt = {dt:.3g} s lets fast particles move more than half a radius per step: they may "
                    f"pass through each other (tunnel); dt: auto would use {ct:.3g} s")
    if dt > cs.dt:
        rod = model.rod_ids[cs.rod] if cs.rod >= 0 else "?"
        return (f"dt = {dt:.3g} s exceeds the stable limit {cs.dt:.3g} s set by rod '{rod}' at "
                f"particle '{model.particle_ids[cs.particle]}' (dt: auto would use {cs.dt * SAFETY:.3g} s)")
    return None


def located(model, effects, dt, integrator, state, step):
    """Where a run blew up, from the last finite state (at `step`): the rod stretched most (the
    growing mode dominates it by then) with the stable step at its particles for the current
    geometry, or, when the fastest particle has no rod, its contact (speed × dt against its
    radius). One clause for the message."""
    x, v = state.x, state.v
    speed = np.sqrt((v ** 2).sum(axis=1)) if model.n_particles else np.zeros(0)
    fast = int(np.argmax(speed)) if len(speed) else -1
    on_rod = model.n_rods and "rods" in (effects or {"rods"}) and fast >= 0 and \
        (model.rod_nodes == fast).any()
    if on_rod or (model.n_rods and not {"collisions", "walls"} & set(effects or ())):
        strain = np.abs(rod_geometry(model, x)[1] - state.eps_p)
        r = int(np.argmax(strain))
        lim = rod_dt(model, effects, integrator, x, r)
        shown = "no stable step (undamped)" if lim <= 0 else f"stable dt there {lim:.3g} s"
        return (f"at step {step} rod '{model.rod_ids[r]}' (elastic strain {strain[r]:.3g}) was "
                f"growing fastest; {shown}, dt = {dt:.3g} s")
    if fast >= 0 and model.radius[fast] > 0:
        r, speed = float(model.radius[fast]), speed.astype(object)    # no overflow warning
        return (f"at step {step} particle '{model.particle_ids[fast]}' moved {speed[fast] * dt / r:.3g} "
                f"radii a step (speed {speed[fast]:.3g} m/s) in its contacts; the contacts' step "
                f"there is {TUNNEL_FRACTION * r / max(speed[fast], 1e-300):.3g} s, dt = {dt:.3g} s")
    return f"at step {step}"


def diagnose(model, effects, dt, integrator, state, reason, strain_bound=False, step=None) -> str:
    """Name the likely cause of a divergence (docs/numerics.md); `step`: the run located the last finite
    state (`state`) at that step: the rod or contact there is named first."""
    msg = _diagnose(model, effects, dt, integrator, state, reason, strain_bound)
    if step is not None and state is not None and np.isfinite(state.x).all() and np.isfinite(state.v).all():
        head, _, tail = msg.partition(": ")
        msg = f"{head}: {located(model, effects, dt, integrator, state, step)}; {tail}"
    return msg


def _diagnose(model, effects, dt, integrator, state, reason, strain_bound=False) -> str:
    cs = critical_dt(model, effects, integrator)
    parts = []
    if strain_bound and state is not None and dt <= cs.dt:
        plastic = [model.rod_ids[r] for r in np.flatnonzero(state.eps_p != 0)]
        r = int(np.argmax(np.abs(rod_geometry(model, state.x)[1])))
        if plastic:
            parts.append(f"mechanism: after rods {', '.join(plastic[:6])} yielded the structure moves "
                         f"without bound (rod '{model.rod_ids[r]}' the most stretched)")
        else:
            parts.append(f"stiffness or damping too low for the load: rod '{model.rod_ids[r]}' "
                         "is stretched beyond any elastic range")
        return f"{reason}: " + "; ".join(parts)
    if cs.reason == "undamped":
        parts.append(no_step_message(model, cs))
    elif dt > cs.dt and cs.rod >= 0:
        parts.append(f"dt = {dt:.3g} s is too large for rod '{model.rod_ids[cs.rod]}' "
                     f"(stable dt ≤ {cs.dt:.3g} s; dt: auto uses {cs.dt * SAFETY:.3g} s)")
    elif integrator == "taylor2" and not np.any(model.damping > 0):
        parts.append("taylor2 gains energy on undamped rods at every dt (amplitude × √(1+(ω dt)²/2) "
                     "per step): use integrator verlet, add damping or reduce dt")
    x = state.x if state is not None else model.x0
    disp = np.sqrt(((x - model.x0) ** 2).sum(axis=1)) if np.isfinite(x).all() else None
    size = float(np.ptp(model.x0, axis=0).max()) if model.n_particles > 1 else 1.0
    if not parts and disp is not None and model.n_rods:
        strain = np.abs(rod_geometry(model, x)[1])
        run = np.flatnonzero(disp > 0.5 * size)
        if len(run):
            names = ", ".join(model.particle_ids[i] for i in run[:5])
            parts.append(f"mechanism: particles {names} run away (displacement > half the structure "
                         "size); check the supports and the yielded rods")
        elif strain.max() > 0.1:
            r = int(np.argmax(strain))
            parts.append(f"stiffness or damping too low for the load: rod '{model.rod_ids[r]}' "
                         f"reached a strain of {strain[r]:.2g}")
    if not parts:
        ct = collision_dt(model, None) if {"collisions", "walls"} & set(effects or ()) else math.inf
        if math.isfinite(cs.dt):
            parts.append(f"dt = {dt:.3g} s (stable limit {cs.dt:.3g} s); try a smaller dt")
        elif math.isfinite(ct):     # no rod bounds the step: the contacts' step does
            parts.append(f"dt = {dt:.3g} s: no rod limits the step, but particles must move at most "
                         f"{TUNNEL_FRACTION:g} of a radius a step (dt: auto would use {ct:.3g} s)")
        else:
            parts.append(f"dt = {dt:.3g} s: no rod limits the step; try a smaller dt")
    return f"{reason}: " + "; ".join(parts)


GEO_TRIGGER = 0.8      # lower dt once it exceeds this fraction of the limit at the current geometry
GEO_TRAVEL = 0.01      # look again after the fastest particle moved this fraction of the shortest rod


def unprojected_dt(model, effects=None, integrator="verlet") -> float:
    """A stable step no rotation of the rods can invalidate: u·K·u ≤ Σ_r k_r (|u_i| + |u_j|)²
    ≤ Σ_i S_i |u_i|² with S_i = Σ k_r·(2, or 1 where the rod's other end is fully supported),
    so ω² ≤ max_i S_i/m_i whatever the directions (the same for the damping). [s]"""
    if model.n_rods == 0 or (effects is not None and "rods" not in effects):
        return math.inf
    fixed = model.support.all(axis=1)
    free = ~fixed
    m = np.where(model.mass > 0, model.mass, np.inf)

    def rows(coef):
        S = np.zeros(model.n_particles)
        for a, b in ((0, 1), (1, 0)):
            i, j = model.rod_nodes[:, a], model.rod_nodes[:, b]
            np.add.at(S, i, coef * np.where(fixed[j], 1.0, 2.0))
        return np.where(free, S / m, 0.0)
    damp = model.damping if (effects is None or "damping" in effects) else np.zeros(model.n_rods)
    dt = oscillator_limit(integrator, rows(model.EA / model.rest_length), rows(damp))
    return float(dt.min())


class GeometryWatch:
    """The stable step as the geometry changes (docs/numerics.md). Off (no cost) where dt is
    within GEO_TRIGGER of `unprojected_dt`: no rotation can then make it unstable. Else the
    runner looks at the state every time the fastest particle may have moved GEO_TRAVEL of the
    shortest rod, less where the rods lie shallow (a function of the state: reproducible), re-evaluates the limit at the current
    rod directions, and lowers dt to SAFETY × it once dt exceeds GEO_TRIGGER × it."""

    def __init__(self, model, effects, integrator, dt, auto=True):
        self.model, self.effects, self.integrator, self.dt = model, effects, integrator, dt
        self.unprojected = unprojected_dt(model, effects, integrator)
        # only for dt: auto (a fixed dt is the user's: it gets its warning, and may diverge)
        self.active = auto and bool(model.n_rods) and dt > GEO_TRIGGER * self.unprojected
        self.next_at = 1 if self.active else 1 << 62
        self.L = float(model.rest_length.min()) if model.n_rods else 1.0
        self.warnings = []

    def look(self, state, done, t):
        """At step `done` (time t): the new dt, or None to keep it; schedules the next look."""
        cs = critical_dt(self.model, self.effects, self.integrator, state.x)
        new = None
        if math.isfinite(cs.dt) and cs.dt > 0 and self.dt > GEO_TRIGGER * cs.dt:
            new = SAFETY * cs.dt
            rod = self.model.rod_ids[cs.rod] if cs.rod >= 0 else "?"
            self.warnings.append(f"at t = {t:.6g} s (step {done}) the geometry stiffened rod '{rod}': stable "
                                 f"limit now {cs.dt:.3g} s; dt lowered from {self.dt:.3g} s to {new:.3g} s")
            self.dt = new
        vmax = float(np.sqrt((state.v ** 2).sum(axis=1)).max()) if len(state.v) else 0.0
        # a rod at angle φ to a component stiffens it by k·cos²φ: a move δ changes that by about
        # 2δ/(L·|cos φ|), and |cos φ| of the stiffest component is about unprojected / limit
        shallow = min(1.0, self.unprojected / cs.dt) if math.isfinite(cs.dt) and cs.dt > 0 else 1.0
        far = GEO_TRAVEL * self.L * shallow / (vmax * self.dt) if vmax > 0 else math.inf
        self.next_at = done + int(min(max(far, 4), 1024))
        return new


REST_MODES_MAX = 1500   # free components up to which the slowest mode is found by a dense solve


def slowest_mode(model, effects=None):
    """(ζ, ω [rad/s], decay rate ζω [1/s]) of the mode that comes to rest last (the smallest ζω)
    of the linearised structure, with the rods' damping projected on each undamped mode (ζ_k =
    φᵀCφ / (2 ω_k φᵀMφ)); None where there is no elastic mode or the model is too large for a
    dense solve."""
    from engine.analysis.statics import stiffness
    free = ~model.support.reshape(-1)
    nf = int(free.sum())
    if model.n_rods == 0 or nf == 0 or nf > REST_MODES_MAX:
        return None
    D = model.x0.shape[1]
    K = stiffness(model)[np.ix_(free, free)]
    damp = model.damping if (effects is None or "damping" in effects) else np.zeros(model.n_rods)
    C = stiffness(model, EA=damp * model.rest_length)[np.ix_(free, free)]
    m = np.repeat(np.where(model.mass > 0, model.mass, np.inf), D)[free]
    s = 1.0 / np.sqrt(m)
    w2, phi = np.linalg.eigh(K * np.outer(s, s))
    scale = max(float(w2.max()), 1e-300)
    keep = w2 > 1e-9 * scale                  # the elastic modes (no mechanisms)
    if not keep.any():
        return None
    w = np.sqrt(w2[keep])
    cs = C * np.outer(s, s)
    c = np.einsum("ik,ij,jk->k", phi[:, keep], cs, phi[:, keep])
    zeta = c / (2 * w)
    rate = zeta * w
    k = int(np.argmin(rate))
    return float(zeta[k]), float(w[k]), float(rate[k])


def rest_warning(model, effects, residual, threshold, t):
    """The warning of a run that ended before `stop: equilibrium` was reached: the slowest mode's
    ζ and the time its residual would need to fall to the threshold (e^(−ζωt) decay)."""
    sm = slowest_mode(model, effects)
    head = (f"not at rest yet at t = {t:.4g} s: the residual {residual:.3g} N is above the equilibrium "
            f"threshold {threshold:.3g} N")
    if sm is None:
        return head + "; raise damping or use mode: static"
    zeta, w, rate = sm
    if rate <= 0:
        return (head + f"; the slowest mode (ω = {w:.3g} rad/s) has no damping (ζ = 0) and never comes "
                "to rest: raise damping or use mode: static")
    need = math.log(max(residual / threshold, 1.0)) / rate
    return (head + f"; the slowest mode has ζ ≈ {zeta:.2g} (ω = {w:.3g} rad/s) and would need about "
            f"{need:.3g} s more; raise damping or use mode: static")
