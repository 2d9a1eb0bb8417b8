"""Event-to-event elastic–perfectly-plastic analysis under proportional loading (small
displacements): the exact answer the dynamic lesson run is compared with.

Start elastic. At each event: solve the tangent structure (yielded rods removed from the
stiffness, their yield forces applied as constant nodal loads) for a unit load increment,
find the smallest load-factor increment that brings another rod to its limit, advance, mark it
yielded; stop when the tangent structure is a mechanism (the collapse load). Returns the
piecewise-linear path (load factor, displacements, rod forces) at every event.
"""
from __future__ import annotations

import numpy as np

from engine.analysis import statics


def _unstrained(model):
    """The same model with rest lengths equal to the initial distances: the increments of a
    linear solve carry no pre-strain force."""
    d = model.x0[model.rod_nodes[:, 1]] - model.x0[model.rod_nodes[:, 0]]
    return model.with_changes(rest_length=np.sqrt((d ** 2).sum(axis=1)))


def event_to_event(model, max_events=None):
    model = _unstrained(model)
    F = model.nodal_loads()
    R = model.n_rods
    yielded = np.zeros(R, bool)
    N = np.zeros(R)
    u = np.zeros((model.n_particles, model.x0.shape[1]))
    lam = 0.0
    events = [{"lambda": 0.0, "u": u.copy(), "N": N.copy(), "yielded": []}]
    order = []
    for _ in range(max_events or R + 1):
        active = np.flatnonzero(~yielded)
        try:
            inc = statics.solve(model, F=F, rods=active)       # per unit load factor
        except statics.Mechanism:
            break
        dN = inc["N"]
        steps = np.full(R, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(dN > 0, (model.yield_tension - N) / dN, np.inf)
            down = np.where(dN < 0, (-model.yield_compression - N) / dN, np.inf)
        steps[active] = np.minimum(up, down)[active]
        k = np.nanargmin(steps)
        dl = steps[k]
        if not np.isfinite(dl):
            break                                              # elastic for ever
        lam += dl
        u = u + dl * inc["u"]
        N = N + dl * dN
        # rods that reach their limit at this event (ties: symmetric structures)
        hit = np.flatnonzero(np.isclose(steps, dl, rtol=1e-9, atol=0) & ~yielded)
        yielded[hit] = True
        N[hit] = np.where(N[hit] > 0, model.yield_tension[hit], -model.yield_compression[hit])
        order.append([model.rod_ids[h] for h in hit])
        events.append({"lambda": lam, "u": u.copy(), "N": N.copy(),
                       "yielded": [model.rod_ids[h] for h in hit]})
        # the yielded rods' constant forces are already in N; the next increment sees only the
        # remaining stiffness, loaded by the increment of F alone (their forces do not change)
    collapse = events[-1]["lambda"] if len(events) > 1 else np.inf
    try:
        statics.solve(model, F=F, rods=np.flatnonzero(~yielded))
        mechanism = False
    except statics.Mechanism:
        mechanism = True
    return {"events": events, "order": order, "collapse_lambda": collapse if mechanism else np.inf,
            "first_yield_lambda": events[1]["lambda"] if len(events) > 1 else np.inf,
            "mechanism": mechanism}


def forces_along_path(model, lam_max=1.0):
    """(K, R) rod forces [N] along the event-to-event path up to load factor lam_max: at every
    event up to it, and at lam_max itself unless the structure collapsed first (N is linear in
    the load factor between events, so these hold its extremes). The nodal loads only, at their
    full values (gravity, schedules and moving loads are not in the path)."""
    path = event_to_event(model)
    events = [e for e in path["events"] if e["lambda"] <= lam_max]
    out = [e["N"] for e in events]
    last = events[-1]
    if last["lambda"] < lam_max:
        m = _unstrained(model)
        yielded = np.isin(model.rod_ids, [r for e in events for r in e["yielded"]])
        try:
            inc = statics.solve(m, F=m.nodal_loads(), rods=np.flatnonzero(~yielded))["N"]
            out.append(last["N"] + (lam_max - last["lambda"]) * inc)
        except statics.Mechanism:
            pass                                     # collapsed before lam_max
    return np.array(out).reshape(-1, model.n_rods)


def residual_forces(model, lam_max):
    """Rod forces after loading to lam_max (past first yield, before collapse) and unloading to
    zero elastically: N(λmax) − λmax·N_elastic. Self-equilibrated."""
    model = _unstrained(model)
    res = event_to_event(model)
    ev = res["events"]
    k = max(i for i, e in enumerate(ev) if e["lambda"] <= lam_max)
    # on the segment after event k, forces grow linearly with the tangent increments
    yielded = np.zeros(model.n_rods, bool)
    for e in ev[1:k + 1]:
        for rid in e["yielded"]:
            yielded[model.rod_ids.index(rid)] = True
    inc = statics.solve(model, F=model.nodal_loads(), rods=np.flatnonzero(~yielded))
    N_max = ev[k]["N"] + (lam_max - ev[k]["lambda"]) * inc["N"]
    N_el = statics.solve(model, F=model.nodal_loads())["N"]
    return N_max - lam_max * N_el


# ---------------------------------------------------------------------------- collapse as a status
COLLAPSE_DISPLACEMENT = 0.10   # docs/numerics.md: largest displacement above 10% of the structure's size
LOOKS_PER_RUN = 250            # collapse-watch looks per run once a rod has yielded (CollapseWatch)
COARSE_LOOKS = 50              # ... and before


class CollapseWatch:
    """Decides status `collapsed` during a run (docs/numerics.md): the rods on their limits, removed,
    leave a mechanism that the intact structure does not have, and the largest displacement
    exceeds 10% of the structure's largest dimension. Records the order in which rods first
    reach their limits (first plastic strain, looked at on a grid of LOOKS_PER_RUN points per run
    once something has yielded, COARSE_LOOKS before; every 10th of them above 1e5 rods). The structure check runs only once the displacement is large,
    once per set of rods on their limits."""

    def __init__(self, model, total_steps=0, start_steps=0, check_every=None):
        from engine.analysis.check import structure_joints
        self.model = model
        self.active = (model.has_yield or bool(model.events) or bool(model.cables.any())) and model.n_rods > 0
        self.removals = []                    # (time, rod ids) of the events (removed_at)
        # looks on a fixed grid of steps, LOOKS_PER_RUN per run, when rods can yield: the yield
        # order and the collapse time are resolved to 0.4% of the duration and do not depend on
        # how the runner chunks the steps (reproducible, docs/numerics.md). Each look stops the launch
        # loop and costs a measure (~1-3 ms of Python and launches here, whatever the size), so
        # the grid is a trade of resolution against the runner's bookkeeping budget.
        # Until a rod first yields nothing can collapse: a coarse grid — the runner's own checks
        # (whose measure it then shares) when the run has at least five of them, else
        # COARSE_LOOKS a run (a short run, or a tiny scene whose checks are rare); from the first
        # plastic dissipation on, the fine one. All functions of the scene: reproducible.
        self.fine = max(16, total_steps // LOOKS_PER_RUN)
        if check_every and total_steps // check_every >= 5:
            self.coarse = max(self.fine, check_every)
        else:
            self.coarse = max(self.fine, total_steps // COARSE_LOOKS)
        self.armed = False
        self.grid = self.coarse if self.active else 1 << 62
        self.start_steps = start_steps
        from engine.model.beams import plastic_names
        self.names = plastic_names(model)      # rods, then (frames) beam ends: what can yield
        self.frame = model.beams is not None
        nq = len(self.names)
        self.order = []                       # groups of indices into names, in the order they yielded
        self.seen = np.zeros(nq, bool)
        self._eps_prev = np.zeros(nq)
        self.flowing = np.zeros(nq, bool)
        self.collapse_time = None
        # a look copies the state: at every grid point up to 1e5 rods, every 10th above
        self.look_every = 1 if model.n_rods <= 100_000 else 10
        self._calls = 0
        self._plastic_seen = 0.0              # plastic dissipation at the last look [J]
        if self.active:
            self.joints = structure_joints(model)
            x = model.x0[self.joints]
            self.size = float(np.ptp(x, axis=0).max()) if len(x) > 1 else 0.0
            self._base = None                 # mechanisms of the intact structure (when first needed)
            self._cache = {}

    @property
    def base(self) -> int:
        if self._base is None:
            from engine.analysis.check import check_structure
            self._base = check_structure(self.model, max_modes=1).count
        return self._base

    def _look(self, eps_p):
        # flowing since the last look: on a limit whatever sets it (yield, or a buckling limit
        # carried by the same plastic law)
        self.flowing = eps_p != self._eps_prev
        self._eps_prev = eps_p.copy()
        new = np.flatnonzero((eps_p != 0) & ~self.seen)
        if len(new):
            # rods first seen together: the larger plastic strain yielded first
            new = new[np.argsort(-np.abs(eps_p[new]), kind="stable")]
            self.order.append(list(new))
            self.seen[new] = True

    def due(self, sim) -> bool:
        """Whether the run stands on a grid point (the runner measures there and calls update)."""
        return self.active and self.size > 0 and (sim.steps_taken - self.start_steps) % self.grid == 0

    def steps_to_next(self, done) -> int:
        """Steps to the next grid point (the runner ends its chunk there)."""
        return self.grid - done % self.grid

    def update(self, sim, measured) -> bool:
        """Call after each chunk with sim.measure()'s dict; True when the run has collapsed.
        Decides only on the grid of steps."""
        if not self.active or self.size <= 0 or (sim.steps_taken - self.start_steps) % self.grid:
            return False
        big = measured["max_displacement"] > COLLAPSE_DISPLACEMENT * self.size
        self._calls += 1
        if not big and self._calls % self.look_every:
            return False
        plastic = measured.get("dissipated_plastic")
        if not self.armed and (plastic is None or plastic > 0):
            self.armed, self.grid = True, self.fine     # something yielded: look closely from now
        if plastic is not None and plastic == self._plastic_seen:
            self.flowing = np.zeros(len(self.names), bool)    # no plastic flow since the last look
        else:                                 # something flowed: copy the plastic strains
            self._plastic_seen = plastic
            eps = sim.plastic_strain()
            if self.frame:                    # and the beams' plastic end rotations
                eps = np.concatenate([eps, sim.get_state().rot["beta_p"].reshape(-1)])
            self._look(eps)
        if not big:
            return False
        from engine.analysis.check import check_structure
        from engine.model.model import yielded
        derived = sim.derived()
        on_limit = yielded(self.model, derived["rod_force"])
        if "removed" in derived:              # a removed rod is gone as a yielded one is
            on_limit = on_limit | derived["removed"]
        on_limit = on_limit | (self.model.cables & (derived["rod_force"] <= 0))   # a slack cable too
        if self.frame:                        # plastic hinges count as on their limit too
            on_limit = np.concatenate([on_limit, derived["hinge"].reshape(-1)])
        on_limit = on_limit | self.flowing
        if not on_limit.any():
            return False                      # an elastic snap-through is not a collapse
        key = tuple(np.flatnonzero(on_limit))
        if key not in self._cache:
            R = self.model.n_rods
            hinges = on_limit[R:].reshape(R, 2) if self.frame else None
            c = check_structure(self.model, max_modes=1, rods=~on_limit[:R], joints=self.joints, hinges=hinges)
            self._cache[key] = c.count > self.base
        if self._cache[key]:
            self.collapse_time = sim.t
            self.on_limit = list(key)
        return self._cache[key]

    def removed_at(self, t, ids):
        """An event removed the rods `ids` at time t [s]: they count as gone from now on, and
        the watch looks closely (the fine grid) as after a first yield."""
        self.removals.append((t, list(ids)))
        if self.active and not self.armed:
            self.armed, self.grid = True, self.fine

    @property
    def message(self) -> str:
        if getattr(self, "removals", None) or not self.order:
            return CollapseWatch._removal_message(self)
        ids = getattr(self, "names", None) or self.model.rod_ids
        frame = getattr(self, "frame", False)
        groups = [(", ".join(ids[r] for r in g[:-1]) + " and " + ids[g[-1]]) if len(g) > 1 else ids[g[0]]
                  for g in self.order]
        limit = ", ".join(ids[r] for r in self.on_limit)
        one = len(self.order) == 1 and len(self.order[0]) == 1
        what = ("hinge", "hinges") if frame and all(r >= len(self.model.rod_ids) for g in self.order for r in g) else \
            ("rod", "rods") if not frame else ("rod or hinge", "rods and hinges")
        reached = (f"{what[0]} {groups[0]} reached its limit" if one else
                   f"{what[1]} {', then '.join(groups)} reached their limits")
        limits = (f"with the hinges and without the rods on their limits ({limit})" if frame else
                  f"without the rods on their limits ({limit})")
        return (f"collapse at t = {self.collapse_time:.4g} s: {reached}; {limits} the structure is a mechanism, and "
                f"the largest displacement passed {COLLAPSE_DISPLACEMENT:.0%} of its size ({self.size:.3g} m)")

    def _removal_message(self) -> str:
        """The collapse message of a run whose events removed rods or whose cables went slack
        (with any rods that yielded)."""
        ids = self.model.rod_ids
        parts = [f"rod{'s' if len(r) > 1 else ''} {', '.join(r)} removed at t = {t:.4g} s"
                 for t, r in self.removals]
        if self.order:
            groups = [" and ".join(ids[r] for r in g) for g in self.order]
            parts.append(f"then {', then '.join(groups)} reached {'its limit' if len(groups) == 1 and len(self.order[0]) == 1 else 'their limits'}")
        gone = ", ".join(ids[r] for r in self.on_limit)
        if not parts:
            parts.append("cables went slack")
        return (f"collapse at t = {self.collapse_time:.4g} s: {'; '.join(parts)}; without the rods "
                f"removed, slack or on their limits ({gone}) the structure is a mechanism, and the largest "
                f"displacement passed {COLLAPSE_DISPLACEMENT:.0%} of its size ({self.size:.3g} m)")
