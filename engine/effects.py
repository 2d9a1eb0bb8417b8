"""Which effects a scene calls for, and the passes that follow from them (SPEC §1 "Effects").

An effect the scene does not call for is not computed at all: the engine builds its list of
passes once from this frozen set, and no kernel code of an absent pass is compiled (the passes
are selected with `ti.static`) or launched.
"""
from __future__ import annotations

import numpy as np

ALL = ("gravity", "loads", "rods", "plasticity", "damping", "collisions", "walls")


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


def passes_for(effects: frozenset, integrator: str, layout="fused") -> tuple:
    """The loops of one step, in order (names as in the engine), for display and tests. Stages
    that run inside one loop are joined with "+" (`stages` splits them).

    layout: "fused" or "atomic" (rod forces scattered), "gather1" (one pass per particle,
    each rod evaluated from both ends) or "gather2" (rods store their forces, then particles
    sum them)."""
    contacts = [p for p, e in (("solve_collisions", "collisions"), ("solve_walls", "walls")) if e in effects]
    rod_parts = [p for p, e in (("plasticity", "plasticity"), ("eval_rod_damping", "damping")) if e in effects]
    gravity = ["eval_gravity"] if "gravity" in effects else []
    verlet = integrator == "verlet"
    kick = ["kick"] if verlet else []
    loads = ["eval_loads"] if "loads" in effects else []
    init = "+".join(["clear_forces"] + gravity)
    if layout == "gather2":
        forces = ["eval_loads_ext"] if loads else []
        if "rods" in effects:
            forces.append("+".join(["eval_rods_store"] + rod_parts))
        forces.append("+".join(["gather_particles"] + gravity + ["apply_supports"] + kick))
        first = ["kick_drift"]
    elif layout == "gather1":
        forces = ["+".join(["gather_forces_both_ends"] + gravity + rod_parts)] + loads \
            + ["+".join(["apply_supports"] + kick)]
        first = ["kick_drift"]
    else:
        rods = ["+".join(["eval_rod_forces"] + rod_parts)] if "rods" in effects else []
        forces = ([] if verlet else [init]) + loads + rods + ["+".join(["apply_supports"] + kick)]
        first = ["kick_drift+" + init]
    if not effects & {"gravity", "loads", "rods"}:
        forces, first = [], ["kick_drift"]     # nothing exerts a force: no force stage at all
    if verlet:
        return tuple(first + contacts + forces)
    if forces:      # taylor2 / euler: each particle's update runs in the supports (gather) loop
        return tuple(forces[:-1] + [f"{forces[-1]}+integrate_{integrator}"] + contacts)
    return tuple([f"integrate_{integrator}"] + contacts)


def stages(passes) -> list:
    """The stage names of a pass list ("a+b" is one loop running stages a and b)."""
    return [s for p in passes for s in p.split("+")]
