"""Events during a run: sudden member loss (`events: [{time: T, remove: ROD}]`, docs/dynamics.md).

An event at time T takes effect at the first step that starts at t ≥ T: step k_e =
ceil(T / dt) of the run, a function of the scene and dt only (the same step whatever the
chunking). The runner ends a chunk there (`steps_to_next`) and calls `apply`: the rod's force
and damping drop to zero at once (`Simulation.remove_rods`), the strain energy it held leaves
with it (the ledger's `dissipated_removal`), and the structure check runs again on the rods that
remain: a mechanism found there is a warning of the run, and the collapse watch (engine/analysis/collapse.py)
then counts the removed rods as gone, so the fall that follows can end `collapsed`.
"""
from __future__ import annotations

import math

import numpy as np

NEVER = 1 << 62


class EventSchedule:
    """The model's events as steps of this run (counted from its first step)."""

    def __init__(self, model, dt, t0=0.0):
        self.model = model
        groups = {}
        for time, rod in model.events:
            k = max(0, math.ceil((time - t0) / dt * (1 - 1e-12)))
            groups.setdefault(k, ([], []))
            groups[k][0].append(int(rod))
            groups[k][1].append(float(time))
        # [(step, ([rod indices], [their event times]))], in step order
        self.pending = sorted(groups.items())
        self._base = None                          # mechanisms of the intact structure

    def steps_to_next(self, done) -> int:
        """Steps from `done` to the next event (the runner ends its chunk there)."""
        return self.pending[0][0] - done if self.pending else NEVER

    def apply(self, sim, done, warnings, watch=None) -> bool:
        """Carry out the events due at step `done`; True if any was. `warnings` (the run's list)
        gets the structure check's mechanisms found there; `watch` (a CollapseWatch) learns of
        the removal."""
        hit = False
        while self.pending and self.pending[0][0] <= done:
            _, (rods, times) = self.pending.pop(0)
            sim.remove_rods(rods)
            ids = [self.model.rod_ids[r] for r in rods]
            gone = sim.removed.copy()
            if self.model.cables.any():            # a slack cable restrains nothing either
                sim.refresh()
                gone |= self.model.cables & (sim.derived()["rod_force"] <= 0)
            for w in self.check(gone, max(times), ids):
                if w not in warnings:
                    warnings.append(w)
            if watch is not None:
                watch.removed_at(max(times), ids)
            hit = True
        return hit

    def check(self, removed, t, ids) -> list:
        """The structure check of the rods that remain (`removed`: the rods gone, the removed
        ones and the slack cables): one warning line per mechanism the removal leaves (none
        when the structure without them is still stable)."""
        from engine.analysis.check import RUN_CHECK_MAX_DOF, check_structure, structure_joints
        model = self.model
        joints = structure_joints(model)          # a joint left with no rod is still a joint
        if int((~model.support[joints]).sum()) > RUN_CHECK_MAX_DOF:
            return []
        if self._base is None:
            self._base = check_structure(model, max_modes=1).count
        c = check_structure(model, rods=np.flatnonzero(~removed), joints=joints)
        if c.count <= self._base:
            return []
        what = f"rod {ids[0]}" if len(ids) == 1 else "rods " + ", ".join(ids)
        slack = [model.rod_ids[r] for r in np.flatnonzero(removed & model.cables) if model.rod_ids[r] not in ids]
        if slack:
            what += f" (and the slack cable{'s' if len(slack) > 1 else ''} {', '.join(slack)})"
        return [f"at t = {t:.4g} s, without {what}: " + w for w in c.warnings()]
