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
        if model.n_loads:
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


def passes_for(effects: frozenset, integrator: str, gather=False) -> tuple:
    """The ordered stages of one step (names as in the engine), for display and tests.
    `gather`: False (scatter layouts), True (the one-pass gather) or "gather2" (the two-pass
    gather: rods store their forces, particles sum them, apply the supports and kick)."""
    contacts = [p for p, e in (("solve_collisions", "collisions"), ("solve_walls", "walls")) if e in effects]
    rod_effects = "+".join(e for e in ("rods", "plasticity", "damping") if e in effects)
    kick_inside = gather == "gather2" and integrator == "verlet"
    if gather == "gather2":
        forces = ["eval_loads_ext"] if "loads" in effects else []
        if "rods" in effects:
            forces.append(f"eval_rods_store({rod_effects})")
        inputs = "+".join(e for e in ("gravity", "loads", "rods") if e in effects)
        forces.append(f"gather_particles({inputs})+supports" + ("+kick" if kick_inside else ""))
    elif gather:   # one fused per-particle pass: gravity and rods, then the loads
        forces = ["eval_particle_forces_gather(" + "+".join(
            e for e in ("gravity", "rods", "plasticity", "damping") if e in effects) + ")"]
        if "loads" in effects:
            forces.append("eval_loads")
    else:
        forces = ["clear_forces"]
        if "gravity" in effects:
            forces.append("eval_gravity")
        if "loads" in effects:
            forces.append("eval_loads")
        if "rods" in effects:
            forces.append("eval_rod_forces" + ("+plasticity" if "plasticity" in effects else ""))
            if "damping" in effects:
                forces.append("eval_rod_damping")
    if gather != "gather2":
        forces.append("apply_supports")
    if integrator == "verlet":
        return tuple(["kick_drift"] + contacts + forces + ([] if kick_inside else ["kick"]))
    return tuple(forces + [f"integrate_{integrator}"] + contacts)
