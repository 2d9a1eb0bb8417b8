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

from . import statics


def _loads(model):
    F = np.zeros((model.n_particles, 2))
    if model.n_loads:
        np.add.at(F, model.load_node, model.load_force)
    return F


def _unstrained(model):
    """The same model with rest lengths equal to the initial distances: the increments of a
    linear solve carry no pre-strain force."""
    d = model.x0[model.rod_nodes[:, 1]] - model.x0[model.rod_nodes[:, 0]]
    return model.with_changes(rest_length=np.sqrt((d ** 2).sum(axis=1)))


def event_to_event(model, max_events=None):
    model = _unstrained(model)
    F = _loads(model)
    R = model.n_rods
    yielded = np.zeros(R, bool)
    N = np.zeros(R)
    u = np.zeros((model.n_particles, 2))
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
    inc = statics.solve(model, F=_loads(model), rods=np.flatnonzero(~yielded))
    N_max = ev[k]["N"] + (lam_max - ev[k]["lambda"]) * inc["N"]
    N_el = statics.solve(model, F=_loads(model))["N"]
    return N_max - lam_max * N_el
