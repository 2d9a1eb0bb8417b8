"""`fpm accuracy SCENE --quantity Q`: a `Problem` from the user's scene.

Q is `rod:ID.force` (strain, plastic_strain, length), `node:ID.displacement` (position,
velocity, reaction) or `state` (every particle's displacement). The reference is exact where
one exists: the linear direct-stiffness solution (engine/analysis/statics.py) when the scene runs to
equilibrium in the linear range (no rod at or past yield, strains at most a tenth of the error
target, no contacts); otherwise a run at a much finer dt (verlet f64), which the output says.
"""
from __future__ import annotations

import math
import os

import numpy as np

from tools.accuracy.problems import Problem

FRACS = (0.9, 0.3, 0.1, 0.03)
QUICK_FRACS = (0.9, 0.3, 0.1)
REFERENCE_REFINE = 10          # the fine-dt reference: the ladder's smallest dt / this
LINEAR_QUANTITIES = {"force", "strain", "displacement", "reaction"}


class QuantityError(ValueError):
    """--quantity names something the scene does not have (one line, exit 2)."""


def parse_quantity(text, scene):
    """('state', None, None) | ('node'|'rod', index, quantity)."""
    from engine.model.scene import NODE_QUANTITIES, ROD_QUANTITIES
    where = f"--quantity {text}"
    if text == "state":
        return "state", None, None
    kind, sep, rest = text.partition(":")
    ident, dot, q = rest.rpartition(".")
    if not sep or not dot or kind not in ("node", "rod"):
        raise QuantityError(f"{where}: expected rod:ID.force, node:ID.displacement or state")
    ids = scene.particle_ids if kind == "node" else scene.rod_ids
    names = NODE_QUANTITIES if kind == "node" else ROD_QUANTITIES
    if ident not in ids:
        shown = ", ".join(ids[:8]) + (", …" if len(ids) > 8 else "")
        raise QuantityError(f"{where}: {os.path.basename(scene.path)} has no {'particle' if kind == 'node' else 'rod'} "
                            f"'{ident}' ({shown})")
    if q not in names:
        raise QuantityError(f"{where}: a {kind} quantity is one of {', '.join(names)}")
    return kind, ids.index(ident), q


def _measure(model, kind, index, q):
    from engine.run.runner import probe_value

    def value(out):
        if kind == "state":
            return (out.state.x - model.x0).reshape(-1)
        return probe_value(model, out.state, out.derived, kind, index, q)
    return value


def _linear(model, effects, kind, index, q, target):
    """(reference, why) from the linear solution, or (None, why not)."""
    from engine.analysis import statics
    if effects & {"collisions", "walls"}:
        return None, "contacts"
    if kind != "state" and q not in LINEAR_QUANTITIES:
        return None, f"{q} has no linear solution"
    try:
        sol = statics.solve(model)
    except statics.Mechanism:
        return None, "the structure is a mechanism"
    N = sol["N"]
    if np.any(N >= model.yield_tension) or np.any(-N >= model.yield_compression):
        return None, "rods yield under the full load"
    eps = np.abs(N / model.EA).max() if model.n_rods else 0.0
    if eps > target / 10:
        return None, f"strains up to {eps:.1g}: the linear solution is off by about that much"
    u = sol["u"]
    if kind == "state":
        return u.reshape(-1), "linear solution (engine/analysis/statics.py)"
    if kind == "node":
        return (u[index] if q == "displacement" else sol["reaction"][index]), "linear solution (engine/analysis/statics.py)"
    return np.array([N[index] if q == "force" else N[index] / model.EA[index]]), "linear solution (engine/analysis/statics.py)"


def scene_problem(path, quantity="state", target=1e-3, fracs=None):
    from engine.run import stability
    from engine.model.effects import infer_effects
    from engine.model.model import build_model
    from engine.model.scene import SceneError, load_scene
    scene = load_scene(path)
    if scene.mode == "static":
        raise SceneError(f"{path}: simulation.mode is static (dynamic relaxation has no physical time "
                         "step): nothing for fpm accuracy to study")
    kind, index, q = parse_quantity(quantity, scene)
    model = build_model(scene)
    effects = infer_effects(model, scene.effects)
    limit, limit_kind = stability.critical_dt(model, effects).dt, "stable limit"
    if effects & {"collisions", "walls"}:
        bound = stability.collision_dt(model, scene.duration) / stability.SAFETY
        if bound < limit:
            limit, limit_kind = bound, (f"contacts: particles move at most "
                                        f"{stability.TUNNEL_FRACTION / stability.SAFETY:g} radius a step")
    if not math.isfinite(limit):
        limit, limit_kind = stability.auto_dt(model, effects, scene.duration) / stability.SAFETY, \
            "nothing limits dt: 2 × the auto dt"
    stop = scene.stop == "equilibrium"
    ref, why = (_linear(model, effects, kind, index, q, target) if stop else (None, "the run does not stop at rest"))
    label = ("largest displacement error / largest displacement" if kind == "state"
             else f"{quantity}: error / |reference|")
    p = Problem(key=os.path.splitext(os.path.basename(path))[0],
                title=f"{scene.name or os.path.basename(path)}: {_words(kind, q, stop)}",
                quantity=label, model=model, start=model.state(), duration=float(scene.duration),
                stop_equilibrium=stop, tolerance=float(scene.tolerance), limit=limit,
                fracs=tuple(fracs or FRACS), measure=_measure(model, kind, index, q), reference=ref,
                reference_kind=why if ref is not None else "", whole_steps=not stop, effects=effects)
    p.limit_kind = limit_kind
    if ref is None:
        p.reference_dt = min(dt for _, dt in p.dts()) / REFERENCE_REFINE
        if p.whole_steps:
            p.reference_dt = p.duration / math.ceil(p.duration / p.reference_dt)
        p.reference_kind = (f"a run at dt = {p.reference_dt:.2g} s (verlet f64, {REFERENCE_REFINE}× below the "
                            f"smallest dt studied; not exact: {why})")
    return p


def _words(kind, q, stop):
    when = "at equilibrium" if stop else "at the end of the run"
    if kind == "state":
        return f"displacements {when}"
    return f"{kind} {q.replace('_', ' ')} {when}"
