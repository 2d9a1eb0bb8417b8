"""Sudden member loss (docs/dynamics.md): the dynamic run of a structure that loses a rod at time
T, against the static redistribution, and the single-degree-of-freedom estimate of the overshoot.

For a linear structure at rest under its loads, removing a rod is the same as applying, at T, the
rod's force as a pair of suddenly applied nodal loads to the structure without it. Each mode of
that structure then oscillates about its new static position; a damped SDOF system released
from rest at distance Δ from its equilibrium overshoots it by Δ·exp(−πζ/√(1 − ζ²)) at half a
damped period, so a rod's force goes from `before` past `after_static` to

    peak ≈ before + (1 + exp(−πζ/√(1 − ζ²))) · (after_static − before),

2.0 undamped. `amplification` = (peak − before) / (after_static − before) is what the run
measures; `sdof_estimate` takes ζ of the mode of the damaged structure that carries most of the
change's strain energy (the modal damping ratio φᵀCφ / 2ω, mass-normalised φ).
"""
from __future__ import annotations

import math

import numpy as np

from engine.analysis import statics

FORMAT = "fpm-member-loss/1"
FLAT = 1e-6     # |after_static − before| below this fraction of the largest change: no ratio


def static_forces(model, rods, F):
    """(R,) exact linear rod forces [N] of the structure of `rods` under F (N, dim), or None
    when it is a mechanism."""
    try:
        return statics.solve(model, F=F, rods=rods)["N"]
    except statics.Mechanism:
        return None


def sdof_amplification(zeta: float) -> float:
    """1 + exp(−πζ/√(1 − ζ²)): the peak of a suddenly applied step over its static value
    (2 undamped; 1 from critical damping on)."""
    if zeta >= 1.0:
        return 1.0
    return 1.0 + math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))


def _matrix(model, rods, coef):
    """(dN, dN) Σ coef_r e eᵀ blocks of the rods (the linear stiffness for coef = EA/L0, the
    damping matrix for coef = C)."""
    return statics.stiffness(model, rods, EA=coef * model.rest_length)


def dominant_mode(model, rods, du):
    """(ω [rad/s], ζ [-], share [-]) of the mode of the structure of `rods` that carries the
    largest part of the strain energy of the displacement change du (N, dim): modes of
    K φ = ω² M φ (lumped masses, free components), mass-normalised; share = that mode's part."""
    free = ~model.support.reshape(-1)
    m = np.repeat(model.mass, model.x0.shape[1])[free]
    K = _matrix(model, rods, model.EA / model.rest_length)[np.ix_(free, free)]
    C = _matrix(model, rods, model.damping)[np.ix_(free, free)]
    ok = m > 0
    if not ok.all():       # massless free components: no dynamics of their own
        return math.nan, math.nan, 0.0
    s = 1.0 / np.sqrt(m)
    w2, Y = np.linalg.eigh(s[:, None] * K * s[None, :])
    phi = s[:, None] * Y                               # φᵀ M φ = I
    q = phi.T @ (m * du.reshape(-1)[free])              # modal coordinates of the change
    energy = 0.5 * np.maximum(w2, 0.0) * q ** 2
    if not energy.sum() > 0:
        return math.nan, math.nan, 0.0
    k = int(np.argmax(energy))
    w = math.sqrt(max(w2[k], 0.0))
    zeta = float(phi[:, k] @ C @ phi[:, k]) / (2.0 * w) if w > 0 else math.inf
    return w, zeta, float(energy[k] / energy.sum())


def peaks(times, forces, at, before, after):
    """(R,) the extreme force after `at` [s] in the direction of the change after − before (the
    farthest from `before` where the change is flat); the sampled extreme refined by the
    parabola through it and its two neighbours (forces (K, R) sampled at times (K,))."""
    times, forces = np.asarray(times), np.asarray(forces)
    sel = np.flatnonzero(times >= at)
    out = np.zeros(forces.shape[1])
    change = after - before
    big = np.abs(change).max() if len(change) else 0.0
    for r in range(forces.shape[1]):
        f = forces[sel, r]
        if not len(f):
            out[r] = np.nan
            continue
        flat = not abs(change[r]) > FLAT * big
        sign = np.sign(f[np.argmax(np.abs(f - before[r]))] - before[r]) if flat else np.sign(change[r])
        g = sign * (f - before[r])
        k = int(np.argmax(g))
        peak = g[k]
        if 0 < k < len(g) - 1:            # the parabola's vertex (evenly spaced samples)
            a, b, c = g[k - 1], g[k], g[k + 1]
            den = a - 2 * b + c
            if den < 0:
                peak = b - (a - c) ** 2 / (8 * den)
        out[r] = before[r] + sign * peak
    return out


def member_loss(model, rod, at, times, forces):
    """The lesson's numbers: `rods` {id: before, after_static, peak, amplification} (forces in N;
    amplification None where the change is flat or the structure without the rod is a
    mechanism) from the run's force history (times (K,), forces (K, R)), and the SDOF estimate
    (`zeta`, `sdof_estimate`, `omega`, `mechanism`)."""
    r = model.rod_ids.index(rod)
    F = model.external_force(at)
    every = np.arange(model.n_rods)
    keep = every[every != r]
    res_before = statics.solve(model, F=F)
    before = res_before["N"]
    try:
        res_after = statics.solve(model, F=F, rods=keep)
        after = res_after["N"]
    except statics.Mechanism:
        res_after, after = None, None
    out = {"format": FORMAT, "rod": rod, "at": float(at), "rods": {}}
    info = {"mechanism": after is None, "zeta": None, "sdof_estimate": None, "omega": None,
            "share": None}
    pk = peaks(times, forces, at, before, after if after is not None else np.zeros_like(before))
    change = (after - before) if after is not None else None
    big = float(np.abs(change).max()) if change is not None else 0.0
    for j, rid in enumerate(model.rod_ids):
        amp = None
        if change is not None and abs(change[j]) > FLAT * big:
            amp = float((pk[j] - before[j]) / change[j])
        out["rods"][rid] = {"before": float(before[j]),
                            "after_static": None if after is None else float(after[j]),
                            "peak": float(pk[j]), "amplification": amp}
    if res_after is not None:
        w, zeta, share = dominant_mode(model, keep, res_after["u"] - res_before["u"])
        if math.isfinite(zeta):
            info.update(zeta=zeta, sdof_estimate=sdof_amplification(zeta), omega=w, share=share)
    return out, info
