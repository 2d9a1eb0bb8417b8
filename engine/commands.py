"""Live edits on a running simulation: the command layer behind `fpm view` (and its tests).

A `Session` owns the model (plain NumPy), the live state and a Taichi simulation with spare
capacity, so adding or removing particles and rods re-uploads arrays without recompiling any
kernel. Each edit is a command: it snapshots (model, state) for undo, changes the model, and
the change takes effect in the next step. Toggling an effect switches to a simulation compiled
for that effect set (cached, so switching back is instant). Dragging is a kinematic grab: the
grabbed particle is held at the cursor (both components restrained while held; its reaction is
the force the hand applies) and released with the drag velocity.
"""
from __future__ import annotations

import math
import os

import numpy as np
import yaml

from . import pool, stability
from .effects import infer_effects
from .model import Model, State, lumped_mass
from .result import write_atomic

ROD_KEYS = ("EA", "yield_tension", "yield_compression", "damping")
DAMPING_RATIO = 0.25   # a first rod's damping: this fraction of the rod–mass pair's critical
                       # damping 2√(k m), about what the lecture scenes use (hyperstatic square ≈ 0.25)
PARTICLE_KEYS = ("mass", "radius", "support_x", "support_y")


class CommandError(ValueError):
    """An edit that cannot be applied (shown to the user, nothing changed)."""


class Session:
    def __init__(self, model: Model, integrator="verlet", precision="f64", requested_effects=None,
                 base_load_force=None, slack=256):
        self.integrator, self.precision = integrator, precision
        self.requested = None if requested_effects is None else set(requested_effects)
        self.model = model
        self.base_load_force = (model.load_force.copy() if base_load_force is None else base_load_force)
        self.load_factor = 1.0
        self.slack = slack
        self.running = False
        self.substeps = 100
        self.dt_fraction = stability.SAFETY   # dt as a fraction of the stable limit (auto: SAFETY)
        self.selection = None          # ("particle", i) | ("rod", r) | None
        self.grab = None               # (i, saved support row)
        self.undo_stack, self.redo_stack = [], []
        self.log = []                  # (command, details) applied, for the window's event log
        self._sims = {}
        self._initial = (model, model.state())
        self._make_sim(model.state())

    # -- simulation plumbing ------------------------------------------------------------------
    @property
    def effects(self):
        return infer_effects(self.model, self.requested)

    def _capacity(self, model):
        return {"particles": model.n_particles + self.slack, "rods": model.n_rods + 2 * self.slack,
                "loads": model.n_loads + 64, "schedule": len(model.sched_t) + 16,
                "moving": model.n_moving + 8, "path": len(model.path_node) + 256}

    def _make_sim(self, state):
        eff = self.effects
        dt = stability.auto_dt(self.model, eff, 1.0) * (self.dt_fraction / stability.SAFETY)
        sim = self._sims.get(eff)
        cap = self._capacity(self.model)
        if sim is None or sim.cap_n < self.model.n_particles or sim.cap_r < self.model.n_rods \
                or sim.cap_l < self.model.n_loads or sim.cap_m < self.model.n_moving \
                or sim.cap_p < len(self.model.path_node):
            sim = pool.acquire(self.model, effects=eff, integrator=self.integrator,   # kept, re-filled
                               precision=self.precision, dt=dt, layout="fused", capacity=cap)
            self._sims[eff] = sim
        else:
            sim.upload_model(self.model)
        sim.dt = dt
        sim.set_state(state)
        self.sim = sim

    def state(self) -> State:
        return self.sim.get_state()

    def _apply(self, name, new_model, new_state=None, **details):
        """Swap in an edited model (keeping the state); record undo and the event log."""
        state = new_state if new_state is not None else self.state()
        self.undo_stack.append(self._snapshot())
        self.redo_stack.clear()
        self.model = new_model
        self._make_sim(state)
        self.log.append((name, details))

    # -- run control --------------------------------------------------------------------------
    def toggle_run(self):
        self.running = not self.running
        self.log.append(("run" if self.running else "pause", {}))

    def step(self, n=None):
        """Advance one frame's worth of substeps (or n)."""
        return self.sim.advance(self.substeps if n is None else n)

    def frame(self):
        if self.running:
            self.step()

    def reset(self):
        self.undo_stack.append(self._snapshot())
        self.model, st = self._initial[0], self._initial[1].copy()
        self.load_factor = 1.0
        self._make_sim(st)
        self.sim.reset_ledgers()
        self.log.append(("reset", {}))

    def set_dt_fraction(self, fraction):
        """dt = fraction × the stable limit (above 1 the explicit step diverges: the paper's lesson)."""
        self.dt_fraction = float(min(max(fraction, 0.01), 2.0))
        st = self.state()
        self._make_sim(st)
        self.log.append(("dt_fraction", {"fraction": self.dt_fraction, "dt": self.sim.dt}))

    def set_substeps(self, n):
        self.substeps = int(max(1, min(100000, n)))

    # -- selection ----------------------------------------------------------------------------
    def pick(self, point, tolerance, positions=None):
        """The particle within `tolerance` [m] of the point, else the nearest rod within it.
        `positions` (N, 2): where the particles are drawn (default: the current state)."""
        x = self.state().x if positions is None else positions
        p = np.asarray(point, float)
        if self.model.n_particles:
            d = np.hypot(*(x - p).T)
            i = int(np.argmin(d))
            if d[i] <= max(tolerance, self.model.radius[i]):
                return ("particle", i)
        if self.model.n_rods:
            a, b = x[self.model.rod_nodes[:, 0]], x[self.model.rod_nodes[:, 1]]
            ab = b - a
            t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
            d = np.hypot(*(a + t[:, None] * ab - p).T)
            r = int(np.argmin(d))
            if d[r] <= tolerance:
                return ("rod", r)
        return None

    def select(self, item):
        self.selection = item
        self.log.append(("select", {"item": None if item is None else [item[0], self._name(item)]}))

    def _name(self, item):
        kind, k = item
        return self.model.particle_ids[k] if kind == "particle" else self.model.rod_ids[k]

    # -- property edits -----------------------------------------------------------------------
    def set_rod(self, r, key, value):
        if key not in ROD_KEYS:
            raise CommandError(f"unknown rod property '{key}'")
        value = float(value)
        if key == "EA" and not value > 0:
            raise CommandError("EA must be positive")
        if key != "EA" and value < 0:
            raise CommandError(f"{key} must not be negative")
        arrays = {"EA": "EA", "yield_tension": "yield_tension", "yield_compression": "yield_compression",
                  "damping": "damping"}
        arr = getattr(self.model, arrays[key]).copy()
        arr[r] = value if not (key.startswith("yield") and value == 0) else np.inf
        if key == "yield_compression" and self.model.euler_load is not None:
            arr[r] = min(arr[r], self.model.euler_load[r])     # buckling still limits it
        self._apply("set_rod", self.model.with_changes(**{arrays[key]: arr}),
                    rod=self.model.rod_ids[r], key=key, value=value)

    def set_particle(self, i, key, value):
        m = self.model
        if key == "mass":
            own = m.own_mass.copy()
            own[i] = max(float(value), 0.0)
            new = m.with_changes(own_mass=own, mass=lumped_mass(m.n_particles, own, m.rod_nodes, m.rod_mass))
        elif key == "radius":
            rad = m.radius.copy()
            rad[i] = max(float(value), 0.0)
            new = m.with_changes(radius=rad)
        elif key in ("support_x", "support_y"):
            sup = m.support.copy()
            sup[i, "xy".index(key[-1])] = bool(value)
            new = m.with_changes(support=sup)
        else:
            raise CommandError(f"unknown particle property '{key}'")
        if new.mass[i] <= 0 and not new.support[i].all():
            raise CommandError(f"particle '{m.particle_ids[i]}' would have no mass and not be fully supported")
        st = self.state()
        st.v[new.support] = 0.0
        self._apply("set_particle", new, st, particle=m.particle_ids[i], key=key, value=value)

    def set_support(self, i, restrained):
        """Restrain (True) or free each of x, y of particle i in one undoable step."""
        m = self.model
        sup = m.support.copy()
        sup[i] = np.asarray(restrained, bool)
        new = m.with_changes(support=sup)
        if new.mass[i] <= 0 and not sup[i].all():
            raise CommandError(f"particle '{m.particle_ids[i]}' has no mass: it must stay fully supported")
        st = self.state()
        st.v[new.support] = 0.0
        self._apply("support", new, st, particle=m.particle_ids[i], support=[c for c, r in zip("xy", sup[i]) if r])

    def set_load_factor(self, factor):
        """One slider for the paper's lesson: every load × factor (raise it until CD yields)."""
        self.load_factor = float(factor)
        new = self.model.with_changes(load_force=self.base_load_force * self.load_factor)
        self._apply("load_factor", new, factor=self.load_factor)

    def set_load(self, k, magnitude, angle_deg):
        """Load k to `magnitude` [N] at `angle_deg` from +x (the base value; the factor applies)."""
        base = self.base_load_force.copy()
        a = math.radians(angle_deg)
        base[k] = [magnitude * math.cos(a), magnitude * math.sin(a)]
        self.base_load_force = base
        self._apply("set_load", self.model.with_changes(load_force=base * self.load_factor),
                    load=k, magnitude=magnitude, angle=angle_deg)

    def add_load(self, i, force):
        m = self.model
        base = np.vstack([self.base_load_force, np.asarray(force, float)[None, :]])
        self.base_load_force = base
        new = m.with_changes(load_node=np.append(m.load_node, np.int32(i)).astype(np.int32),
                             load_force=base * self.load_factor,
                             load_ramp=np.append(m.load_ramp, 0.0),
                             load_sched_start=np.append(m.load_sched_start, -1).astype(np.int32),
                             load_sched_len=np.append(m.load_sched_len, 0).astype(np.int32))
        self._apply("add_load", new, node=m.particle_ids[i], force=list(map(float, force)))

    def deck_path(self) -> list:
        """A path for "drive a load across": the structure's lowest particles (within 1% of its
        size of the lowest one), left to right, as ids; [] when fewer than two."""
        m = self.model
        if m.n_particles < 2:
            return []
        x = m.x0
        size = float(np.ptp(x, axis=0).max()) or 1.0
        low = np.flatnonzero(x[:, 1] <= x[:, 1].min() + 0.01 * size)
        low = low[np.argsort(x[low, 0], kind="stable")]
        return [m.particle_ids[i] for i in low] if len(low) >= 2 else []

    def drive_load(self, path=None, force=(0.0, -100e3), speed=2.0, start=None):
        """Send a load `force` [N] (fx, fy; default 100 kN down) across the structure: it
        travels along `path` (particle ids or indices, at least two, joined by straight segments
        between their reference positions; default `deck_path()`) at `speed` [m/s], starting
        now (or at time `start` [s]), shared between the two end particles of the segment it is
        on (SPEC §2). Returns its index among the moving loads; undo removes it."""
        m = self.model
        path = self.deck_path() if path is None else path
        index = {pid: i for i, pid in enumerate(m.particle_ids)}
        nodes = []
        for p in path:
            if isinstance(p, str):
                if p not in index:
                    raise CommandError(f"unknown particle '{p}'")
                p = index[p]
            p = int(p)
            if not 0 <= p < m.n_particles:
                raise CommandError(f"no particle {p}")
            if nodes and (p == nodes[-1] or not np.any(m.x0[p] != m.x0[nodes[-1]])):
                raise CommandError(f"the path's segment from '{m.particle_ids[nodes[-1]]}' to "
                                   f"'{m.particle_ids[p]}' has zero length")
            nodes.append(p)
        if len(nodes) < 2:
            raise CommandError("a moving load needs a path of at least two particles")
        speed = float(speed)
        if not (math.isfinite(speed) and speed > 0):
            raise CommandError("the speed must be a positive number [m/s]")
        force = np.asarray(force, float).reshape(2)
        if not np.isfinite(force).all():
            raise CommandError("the force must be finite")
        t0 = self.sim.t if start is None else float(start)
        new = m.with_moving_load(nodes, force, speed, start=t0)
        self._apply("drive_load", new, path=[m.particle_ids[i] for i in nodes],
                    force=[float(v) for v in force], speed=speed, start=t0)
        return new.n_moving - 1

    def set_effect(self, name, on):
        eff = set(self.effects)
        (eff.add if on else eff.discard)(name)
        st = self.state()
        self.undo_stack.append(self._snapshot())
        self.requested = eff
        self._make_sim(st)
        self.log.append(("effect", {"name": name, "on": bool(on), "passes": list(self.sim.passes)}))

    # -- building -----------------------------------------------------------------------------
    def add_particle(self, pos, mass=1.0, pid=None):
        m, st = self.model, self.state()
        pid = pid or fresh_id(m.particle_ids, "N")
        own = np.append(m.own_mass, mass)
        new = m.with_changes(
            particle_ids=m.particle_ids + [pid], x0=np.vstack([m.x0, pos]), v0=np.vstack([m.v0, [0, 0]]),
            own_mass=own, radius=np.append(m.radius, 0.0), support=np.vstack([m.support, [False, False]]),
            mass=lumped_mass(m.n_particles + 1, own, m.rod_nodes, m.rod_mass))
        st2 = State(np.vstack([st.x, pos]), np.vstack([st.v, [0, 0]]), st.eps_p, st.t)
        self._apply("add_particle", new, st2, id=pid, pos=list(map(float, pos)))
        return new.n_particles - 1

    def rod_between(self, i, j):
        """Index of the rod joining particles i and j (either way round), else None."""
        n = self.model.rod_nodes
        hit = np.flatnonzero(((n[:, 0] == i) & (n[:, 1] == j)) | ((n[:, 0] == j) & (n[:, 1] == i)))
        return int(hit[0]) if len(hit) else None

    def add_rod(self, i, j, EA=None, rid=None, **props):
        m, st = self.model, self.state()
        if i == j:
            raise CommandError("a rod needs two different particles")
        dup = self.rod_between(i, j)
        if dup is not None:
            raise CommandError(f"no rod added: {m.rod_ids[dup]} already joins "
                               f"{m.particle_ids[i]} and {m.particle_ids[j]}")
        L0 = float(np.hypot(*(st.x[j] - st.x[i])))
        if L0 <= 0:
            raise CommandError("the two particles are at the same place")
        EA_new = EA or (float(np.median(m.EA)) if m.n_rods else 1e7)
        mpl = float(np.median(m.rod_mass / m.rest_length)) if m.n_rods else 0.0
        if m.n_rods:
            damping = float(np.median(m.damping))
        else:   # the first rod: damped like a lecture scene, so a first triangle settles
            m_end = 0.5 * (m.mass[i] + m.mass[j]) + 0.5 * mpl * L0
            damping = DAMPING_RATIO * 2.0 * math.sqrt(EA_new / L0 * max(m_end, 1e-9))
        rid = rid or fresh_id(m.rod_ids, "R")
        rod_mass = np.append(m.rod_mass, mpl * L0)
        nodes = np.vstack([m.rod_nodes, [i, j]]).astype(np.int32)
        new = m.with_changes(
            rod_ids=m.rod_ids + [rid], rod_nodes=nodes, rest_length=np.append(m.rest_length, L0),
            EA=np.append(m.EA, EA_new),
            yield_tension=np.append(m.yield_tension, props.get("yield_tension", np.inf)),
            yield_compression=np.append(m.yield_compression, props.get("yield_compression", np.inf)),
            damping=np.append(m.damping, props.get("damping", damping)), rod_mass=rod_mass,
            euler_load=None if m.euler_load is None else np.append(m.euler_load, np.inf),
            mass=lumped_mass(m.n_particles, m.own_mass, nodes, rod_mass))
        st2 = State(st.x, st.v, np.append(st.eps_p, 0.0), st.t)
        self._apply("add_rod", new, st2, id=rid, nodes=[m.particle_ids[i], m.particle_ids[j]])
        return new.n_rods - 1

    def delete(self, item):
        kind, k = item
        m, st = self.model, self.state()
        if kind == "rod":
            keep = np.arange(m.n_rods) != k
            nodes = m.rod_nodes[keep]
            new = m.with_changes(
                rod_ids=[r for q, r in enumerate(m.rod_ids) if q != k], rod_nodes=nodes,
                rest_length=m.rest_length[keep], EA=m.EA[keep], yield_tension=m.yield_tension[keep],
                yield_compression=m.yield_compression[keep], damping=m.damping[keep],
                rod_mass=m.rod_mass[keep], mass=lumped_mass(m.n_particles, m.own_mass, nodes, m.rod_mass[keep]),
                euler_load=None if m.euler_load is None else m.euler_load[keep])
            st2 = State(st.x, st.v, st.eps_p[keep], st.t)
            name = m.rod_ids[k]
        else:
            keep_p = np.arange(m.n_particles) != k
            keep_r = ~(m.rod_nodes == k).any(axis=1)
            remap = np.cumsum(keep_p) - 1
            nodes = remap[m.rod_nodes[keep_r]].astype(np.int32)
            keep_l = m.load_node != k
            own = m.own_mass[keep_p]
            new = m.with_changes(
                particle_ids=[p for q, p in enumerate(m.particle_ids) if q != k], x0=m.x0[keep_p],
                v0=m.v0[keep_p], own_mass=own, radius=m.radius[keep_p], support=m.support[keep_p],
                rod_ids=[r for q, r in enumerate(m.rod_ids) if keep_r[q]], rod_nodes=nodes,
                rest_length=m.rest_length[keep_r], EA=m.EA[keep_r], yield_tension=m.yield_tension[keep_r],
                yield_compression=m.yield_compression[keep_r], damping=m.damping[keep_r],
                rod_mass=m.rod_mass[keep_r], mass=lumped_mass(int(keep_p.sum()), own, nodes, m.rod_mass[keep_r]),
                load_node=remap[m.load_node[keep_l]].astype(np.int32), load_force=m.load_force[keep_l],
                load_ramp=m.load_ramp[keep_l], load_sched_start=m.load_sched_start[keep_l],
                load_sched_len=m.load_sched_len[keep_l],
                euler_load=None if m.euler_load is None else m.euler_load[keep_r])
            new = _moving_without(new, m, k, remap)
            self.base_load_force = self.base_load_force[keep_l]
            st2 = State(st.x[keep_p], st.v[keep_p], st.eps_p[keep_r], st.t)
            name = m.particle_ids[k]
        bad = np.flatnonzero((new.mass <= 0) & ~new.support.all(axis=1))
        if len(bad):
            raise CommandError(f"deleting '{name}' would leave particle '{new.particle_ids[bad[0]]}' "
                               "without mass; give it a mass or a support first")
        self.selection = None
        self._apply("delete", new, st2, kind=kind, id=name)

    # -- drag (kinematic grab) ----------------------------------------------------------------
    def grab_start(self, i):
        self.grab = (i, self.model.support[i].copy())
        self._drag_v = np.zeros(2)          # [m/s], the hand's velocity at release
        sup = self.model.support.copy()
        sup[i] = True
        self.model = self.model.with_changes(support=sup)
        st = self.state()
        self.sim.upload_model(self.model)
        self.sim.set_state(st)
        self.log.append(("grab", {"particle": self.model.particle_ids[i]}))

    def grab_move(self, pos, frame_dt=1 / 60):
        i = self.grab[0]
        st = self.state()
        st.v[i] = 0.0
        self._drag_v = (np.asarray(pos, float) - st.x[i]) / frame_dt
        st.x[i] = pos
        self.sim.set_state(st)

    def grab_end(self):
        i, saved = self.grab
        sup = self.model.support.copy()
        sup[i] = saved
        self.model = self.model.with_changes(support=sup)
        st = self.state()
        st.v[i] = np.where(saved, 0.0, self._drag_v)
        self.sim.upload_model(self.model)
        self.sim.set_state(st)
        self.grab = None
        self.log.append(("release", {"particle": self.model.particle_ids[i], "pos": list(map(float, st.x[i]))}))

    # -- undo / redo --------------------------------------------------------------------------
    def _snapshot(self):
        return (self.model, self.state(), self.load_factor, self.base_load_force.copy(), self.requested)

    def _swap(self, source, target, name):
        if not source:
            return False
        target.append(self._snapshot())
        self.model, st, self.load_factor, self.base_load_force, self.requested = source.pop()
        self._make_sim(st)
        self.log.append((name, {}))
        return True

    def undo(self):
        """Back to the state before the last edit (exact: the same model object and state)."""
        return self._swap(self.undo_stack, self.redo_stack, "undo")

    def redo(self):
        return self._swap(self.redo_stack, self.undo_stack, "redo")

    # -- saving -------------------------------------------------------------------------------
    def scene_document(self, name=None):
        """The current structure (at its current positions) as an fpm-scene/1 document."""
        m, st = self.model, self.state()
        parts = []
        for i, pid in enumerate(m.particle_ids):
            p = {"id": pid, "pos": [float(st.x[i, 0]), float(st.x[i, 1])]}
            if m.own_mass[i] > 0:
                p["mass"] = float(m.own_mass[i])
            if m.radius[i] > 0:
                p["radius"] = float(m.radius[i])
            if np.any(st.v[i]):
                p["vel"] = [float(st.v[i, 0]), float(st.v[i, 1])]
            if m.support[i].any():
                p["support"] = [c for c, s in zip("xy", m.support[i]) if s]
            parts.append(p)
        rods = []
        for r, rid in enumerate(m.rod_ids):
            d = {"id": rid, "nodes": [m.particle_ids[m.rod_nodes[r, 0]], m.particle_ids[m.rod_nodes[r, 1]]],
                 "EA": float(m.EA[r]), "rest_length": float(m.rest_length[r])}
            for key in ("yield_tension", "yield_compression"):
                if np.isfinite(getattr(m, key)[r]):
                    d[key] = float(getattr(m, key)[r])
            if m.euler_load is not None and np.isfinite(m.euler_load[r]):   # as EI with k = 1
                d["EI"] = float(m.euler_load[r] * m.rest_length[r] ** 2 / math.pi ** 2)
            if m.damping[r] > 0:
                d["damping"] = float(m.damping[r])
            if m.rod_mass[r] > 0:
                d["mass"] = float(m.rod_mass[r])
            rods.append(d)
        loads = []
        for k in range(m.n_loads):
            ld = {"node": m.particle_ids[m.load_node[k]], "force": [float(v) for v in m.load_force[k]]}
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
        doc = {"format": "fpm-scene/1", "name": name or m.name,
               "simulation": {"dt": "auto", "integrator": self.integrator, "precision": self.precision},
               "particles": parts, "rods": rods, "loads": loads}
        if self.requested is not None:
            doc["effects"] = sorted(self.effects)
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

    def save(self, path):
        write_atomic(path, yaml.safe_dump(self.scene_document(), sort_keys=False))
        self.log.append(("save", {"path": os.path.basename(path)}))


def _moving_without(new, old, k, remap):
    """`new` (particle k of `old` deleted) with the moving loads whose path uses k dropped and
    the others' paths renumbered."""
    out = new.with_changes(**{f: getattr(Model, "__dataclass_fields__")[f].default_factory()
                              for f in ("move_force", "move_speed", "move_start", "move_ramp",
                                        "move_sched_start", "move_sched_len", "move_path_start",
                                        "move_path_len", "path_node", "path_s")})
    for q, path in enumerate(old.moving_paths()):
        if k in path:
            continue
        out = out.with_moving_load(remap[path], old.move_force[q], old.move_speed[q],
                                   old.move_start[q], old.move_ramp[q])
        if old.move_sched_start[q] >= 0:         # keep its schedule rows (they stay in sched_*)
            out.move_sched_start[-1] = old.move_sched_start[q]
            out.move_sched_len[-1] = old.move_sched_len[q]
    return out


def fresh_id(ids, prefix):
    """The id the next add gives: prefix + the first free number from len(ids) + 1 ("N4")."""
    taken = set(ids)
    k = len(ids) + 1
    while f"{prefix}{k}" in taken:
        k += 1
    return f"{prefix}{k}"
