"""A model with some rods left out: the one place that lists the Model arrays kept per rod
(Session.delete in engine/session/commands.py, the force method's stage models)."""
from __future__ import annotations

import numpy as np


def rod_subset(model, keep, rod_nodes=None) -> dict:
    """`Model.with_changes` keywords for only the rods `keep` (a boolean mask or indices, in
    order); `rod_nodes` replaces their end indices (after a particle was deleted). Particle
    masses are the caller's: lumped again or kept."""
    sel = np.flatnonzero(keep) if np.asarray(keep).dtype == bool else np.asarray(keep, int)
    new_index = {int(r): k for k, r in enumerate(sel)}     # the events of the rods kept
    cables = model.tension_only
    return dict(
        tension_only=None if cables is None else np.asarray(cables, bool)[sel],
        events=tuple((t, new_index[r]) for t, r in model.events if r in new_index),
        rod_ids=[model.rod_ids[r] for r in sel],
        rod_nodes=model.rod_nodes[sel] if rod_nodes is None else rod_nodes,
        rest_length=model.rest_length[sel], EA=model.EA[sel], yield_tension=model.yield_tension[sel],
        yield_compression=model.yield_compression[sel], damping=model.damping[sel],
        rod_mass=model.rod_mass[sel], euler_load=None if model.euler_load is None else model.euler_load[sel])
