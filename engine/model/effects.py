"""Which effects a scene calls for (docs/numerics.md "Effects"): gravity, loads, rods, plasticity, damping,
collisions, walls.

An effect the scene does not call for is not computed at all: the plan (engine/core/plan.py) is built
once from this frozen set, the step's loops (engine/core/stages.py) from the plan, and no kernel code
of an absent effect is compiled (`ti.static`) or launched.
"""
from __future__ import annotations

import numpy as np


def infer_effects(model, requested=None) -> frozenset:
    """The scene's `effects:` list when given, else what its content calls for."""
    if requested is not None:
        eff = set(requested)
    else:
        eff = set()
        if np.any(model.gravity != 0):
            eff.add("gravity")
        if model.n_loads or getattr(model, "n_moving", 0):    # a moving load is a load
            eff.add("loads")
        if model.n_rods:
            eff.add("rods")
            if model.has_yield:
                eff.add("plasticity")
            if np.any(model.damping > 0):
                eff.add("damping")
        if np.count_nonzero(model.radius > 0) >= 2:
            eff.add("collisions")
        if model.walls is not None:
            eff.add("walls")
    # plasticity and damping live in the rod pass: without rods there is nothing to yield or damp
    if "rods" not in eff:
        eff -= {"plasticity", "damping"}
    return frozenset(eff)
