"""The scene writer behind `Session.save` (engine/session/commands.py): the current structure as an
fpm-scene/1 document, checked by the loader itself before it is written, so a file the editor
writes is one `fpm run` reads back."""
from __future__ import annotations

import math

import numpy as np
import yaml

from engine.run.result import write_atomic
from engine.model.scene import SceneError, load_scene


class SceneWriteError(ValueError):
    """A document the loader refuses (nothing was written)."""


def scene_document(model, state, integrator, precision, effects=None, name=None) -> dict:
    """The structure (at the state's positions and velocities) as an fpm-scene/1 document;
    `effects` (a set) is written only when the user chose the effects."""
    m, st = model, state
    b = m.beams                  # a frame's keys (docs/frames.md); its beams start unbent where saved
    parts = []
    for i, pid in enumerate(m.particle_ids):
        p = {"id": pid, "pos": [float(v) for v in st.x[i]]}
        if m.own_mass[i] > 0:
            p["mass"] = float(m.own_mass[i])
        if m.radius[i] > 0:
            p["radius"] = float(m.radius[i])
        if np.any(st.v[i]):
            p["vel"] = [float(v) for v in st.v[i]]
        sup = [c for c, s in zip("xyz", m.support[i]) if s] + (["rz"] if b is not None and b.rz[i] else [])
        if sup:
            p["support"] = sup
        if b is not None and b.own_inertia[i] > 0:
            p["inertia"] = float(b.own_inertia[i])
        parts.append(p)
    rods = []
    for r, rid in enumerate(m.rod_ids):
        d = {"id": rid, "nodes": [m.particle_ids[m.rod_nodes[r, 0]], m.particle_ids[m.rod_nodes[r, 1]]],
             "EA": float(m.EA[r]), "rest_length": float(m.rest_length[r])}
        for key in ("yield_tension", "yield_compression"):
            if np.isfinite(getattr(m, key)[r]):          # inf: no limit, the loader's absent key
                d[key] = float(getattr(m, key)[r])
        if m.euler_load is not None and np.isfinite(m.euler_load[r]):   # as EI with k = 1
            d["EI"] = float(m.euler_load[r] * m.rest_length[r] ** 2 / math.pi ** 2)
        if b is not None and b.is_beam[r]:
            d["type"], d["EI"] = "beam", float(b.EI[r])
            if b.release[r].any():
                d["release"] = [e for e, on in zip(("start", "end"), b.release[r]) if on]
            if np.isfinite(b.plastic_moment[r]):
                d["plastic_moment"] = float(b.plastic_moment[r])
        if m.damping[r] > 0:
            d["damping"] = float(m.damping[r])
        if m.rod_mass[r] > 0:
            d["mass"] = float(m.rod_mass[r])
        rods.append(d)
    loads = []
    for k in range(m.n_loads):
        ld = {"node": m.particle_ids[m.load_node[k]], "force": [float(v) for v in m.load_force[k]]}
        if b is not None and b.load_moment[k] != 0:
            ld["moment"] = float(b.load_moment[k])
        if m.load_ramp[k] > 0:
            ld["ramp"] = float(m.load_ramp[k])
        elif m.load_sched_start[k] >= 0:
            s0, n = m.load_sched_start[k], m.load_sched_len[k]
            ld["schedule"] = [[float(m.sched_t[q]), float(m.sched_f[q])] for q in range(s0, s0 + n)]
        loads.append(ld)
    for q, path in enumerate(m.moving_paths()):
        loads.append({"moving": {"path": [m.particle_ids[i] for i in path], "speed": float(m.move_speed[q]),
                                 "start": float(m.move_start[q])},
                      "force": [float(v) for v in m.move_force[q]]})
        if m.move_ramp[q] > 0:
            loads[-1]["ramp"] = float(m.move_ramp[q])
        elif m.move_sched_start[q] >= 0:
            s0, n = m.move_sched_start[q], m.move_sched_len[q]
            loads[-1]["schedule"] = [[float(m.sched_t[i]), float(m.sched_f[i])] for i in range(s0, s0 + n)]
    doc = {"format": "fpm-scene/1", "name": name or m.name, **({"dimension": 3} if m.dim == 3 else {}),
           "simulation": {"dt": "auto", "integrator": integrator, "precision": precision},
           "particles": parts, "rods": rods, "loads": loads}
    if effects is not None:
        doc["effects"] = sorted(effects)
    if np.any(m.gravity):
        doc["gravity"] = [float(g) for g in m.gravity]
    if np.any(m.radius > 0):
        doc["collisions"] = {"restitution": float(m.restitution)}
    if m.walls:
        w = {"restitution": float(m.walls["restitution"])}
        if m.walls.get("box") is not None:
            w["box"] = [float(v) for v in m.walls["box"]]
        if m.walls.get("ground") is not None:
            w["ground"] = float(m.walls["ground"])
        doc["walls"] = w
    return doc


def write_scene(path, doc):
    """Write `doc` as YAML to `path` (atomically), after the loader has read that very text
    (engine.model.scene.load_scene): SceneWriteError with the loader's message, and no file, when it
    would refuse it."""
    text = yaml.safe_dump(doc, sort_keys=False)
    try:
        load_scene(path, text=text)
    except SceneError as e:
        raise SceneWriteError(f"not saved: the loader would refuse it: {e}") from None
    write_atomic(path, text)
