"""Live edits on a running simulation: the command layer behind `fpm view` (and its tests).

A `Session` owns the model (plain NumPy) and its edits with undo/redo; it runs through a
`RunControl` (engine/session/commands_run.py: the cached Taichi simulations, run/pause, substeps, dt) and
saves through the scene writer (engine/session/commands_scene.py, checked by the loader). Each edit is a
command: it snapshots (model, state) for undo, changes the model, and the change takes effect in
the next step. Rod values are checked by the loader's own rule (engine/model/scene.py). Dragging is a
kinematic grab: the grabbed particle is held at the cursor (both components restrained while
held; its reaction is the force the hand applies) and released with the drag velocity.
"""
from __future__ import annotations

import math
import os

import numpy as np

from engine.session.commands_run import RunControl
from engine.session.commands_scene import SceneWriteError, scene_document, write_scene
from engine.model.effects import infer_effects
from engine.model.model import Model, State, lumped_mass, row_norm
from engine.model.scene import SceneError, Ctx, rod_prop
from engine.model.subset import rod_subset

ROD_KEYS = ("EA", "yield_tension", "yield_compression", "damping")
DAMPING_RATIO = 0.25   # a first rod's damping: this fraction of the rod–mass pair's critical
                       # damping 2√(k m), about what the lecture scenes use (hyperstatic square ≈ 0.25)
PARTICLE_KEYS = ("mass", "radius", "support_x", "support_y")


class CommandError(ValueError):
    """An edit that cannot be applied (shown to the user, nothing changed)."""


class Session:
    def __init__(self, model: Model, integrator="verlet", precision="f64", requested_effects=None,
                 base_load_force=None, slack=256, settings=None, fixed_dt=None):
        """`settings`, `fixed_dt`: the scene's run settings and its own dt, if a number
        (`Session.for_scene` passes both): the live run then reaches `fpm run`'s verdict."""
        self.integrator, self.precision = integrator, precision
        self.requested = None if requested_effects is None else set(requested_effects)
        self.model = model
        self.base_load_force = (model.load_force.copy() if base_load_force is None else base_load_force)
        self.load_factor = 1.0
        self.run = RunControl(integrator, precision, slack, settings=settings, fixed_dt=fixed_dt)
        self.selection = None          # ("particle", i) | ("rod", r) | None
        self.grab = None               # (i, saved support row)
        self.undo_stack, self.redo_stack = [], []
        self.log = []                  # (command, details) applied, for the window's event log
        self._initial = (model, model.state())
        self._make_sim(model.state())

    @classmethod
    def for_scene(cls, scene, model=None, **options):
        """A session on `scene` with `fpm run`'s settings for it (dt, duration, stop, tolerance)."""
        from engine.model.model import build_model
        from engine.run.runner import settings_for
        model = model or build_model(scene)
        fixed = None if scene.dt in (None, "auto") else float(scene.dt)
        # a static-mode scene runs in physical time here (relaxation has no motion to watch)
        settings = settings_for(scene, model) if scene.mode != "static" else None
        return cls(model, integrator=scene.integrator, precision=scene.precision,
                   requested_effects=scene.effects, settings=settings, fixed_dt=fixed, **options)

    # -- run control (engine/session/commands_run.py) -------------------------------------------------
    @property
    def effects(self):
        return infer_effects(self.model, self.requested)

    @property
    def sim(self):
        return self.run.sim

    @property
    def running(self):
        return self.run.running

    @running.setter
    def running(self, on):
        self.run.running = on

    @property
    def substeps(self):
        return self.run.substeps

    @property
    def dt_fraction(self):
        return self.run.dt_fraction

    def _make_sim(self, state):
        self.run.load(self.model, self.effects, state)

    def state(self) -> State:
        return self.run.state()

    def _apply(self, name, new_model, new_state=None, **details):
        """Swap in an edited model (keeping the state); record undo and the event log."""
        state = new_state if new_state is not None else self.state()
        self.undo_stack.append(self._snapshot())
        self.redo_stack.clear()
        self.model = new_model
        self._make_sim(state)
        self.log.append((name, details))

    def toggle_run(self):
        self.run.toggle()
        self.log.append(("run" if self.running else "pause", {}))

    def step(self, n=None):
        """Advance one frame's worth of substeps (or n)."""
        return self.run.step(n)

    def frame(self):
        self.run.frame()

    def reset(self):
        self.undo_stack.append(self._snapshot())
        self.model, st = self._initial[0], self._initial[1].copy()
        self.load_factor = 1.0
        self._make_sim(st)
        self.sim.reset_ledgers()
        self.log.append(("reset", {}))

    def set_dt_fraction(self, fraction):
        """dt = fraction × the stable limit (above 1 the explicit step diverges: the paper's lesson)."""
        self.run.set_dt_fraction(fraction, self.model, self.effects, self.state())
        self.log.append(("dt_fraction", {"fraction": self.dt_fraction, "dt": self.sim.dt}))

    def set_substeps(self, n):
        self.run.set_substeps(n)

    # -- selection ----------------------------------------------------------------------------
    def pick(self, point, tolerance, positions=None):
        """The particle within `tolerance` [m] of the point, else the nearest rod within it.
        `positions` (N, 2): where the particles are drawn (default: the current state)."""
        x = self.state().x if positions is None else positions
        p = np.asarray(point, float)
        if self.model.n_particles:
            d = row_norm(x - p)             # any dimension (hypot bit for bit in 2D)
            i = int(np.argmin(d))
            if d[i] <= max(tolerance, self.model.radius[i]):
                return ("particle", i)
        if self.model.n_rods:
            a, b = x[self.model.rod_nodes[:, 0]], x[self.model.rod_nodes[:, 1]]
            ab = b - a
            t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
            d = row_norm(a + t[:, None] * ab - p)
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
        """Rod r's `key` to `value`, checked by the loader's rule for that key (engine/model/scene.py:
        EA and yield forces positive, damping not negative); a yield force of inf is no limit,
        as the key left out of a scene."""
        if key not in ROD_KEYS:
            raise CommandError(f"unknown rod property '{key}'")
        value = float(value)
        if not (key.startswith("yield") and value == math.inf):
            value = loader_rule(key, value, f"rod {self.model.rod_ids[r]}: {key}")
        arr = getattr(self.model, key).copy()
        arr[r] = value
        if key == "yield_compression" and self.model.euler_load is not None:
            arr[r] = min(arr[r], self.model.euler_load[r])     # buckling still limits it
        self._apply("set_rod", self.model.with_changes(**{key: arr}),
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
        elif key in ("support_x", "support_y", "support_z")[:m.dim]:
            sup = m.support.copy()
            sup[i, "xyz".index(key[-1])] = bool(value)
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
        self._apply("support", new, st, particle=m.particle_ids[i], support=[c for c, r in zip("xyz", sup[i]) if r])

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

    def set_load_force(self, k, force):
        """Load k to the vector `force` [N] (dim components; the base value, the factor applies)."""
        base = self.base_load_force.copy()
        base[k] = np.asarray(force, float).reshape(self.model.dim)
        self.base_load_force = base
        self._apply("set_load", self.model.with_changes(load_force=base * self.load_factor),
                    load=k, force=[float(v) for v in base[k]])

    def add_load(self, i, force):
        self._not_on_frames("adding a load")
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
        on (docs/scene-format.md). Returns its index among the moving loads; undo removes it."""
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
    def _not_on_frames(self, what):
        """Frames (beams) keep per-rod and per-particle tables (engine/model/beams.py) that the
        window's building does not carry yet: refused in one line (docs/frames.md)."""
        if getattr(self.model, "beams", None) is not None:
            raise CommandError(f"{what}: not on a frame yet (a scene with beams is edited in its file)")

    def add_particle(self, pos, mass=1.0, pid=None):
        self._not_on_frames("adding a particle")
        m, st = self.model, self.state()
        pid = pid or fresh_id(m.particle_ids, "N")
        own = np.append(m.own_mass, mass)
        new = m.with_changes(
            particle_ids=m.particle_ids + [pid], x0=np.vstack([m.x0, pos]), v0=np.vstack([m.v0, np.zeros(m.dim)]),
            own_mass=own, radius=np.append(m.radius, 0.0), support=np.vstack([m.support, np.zeros(m.dim, bool)]),
            mass=lumped_mass(m.n_particles + 1, own, m.rod_nodes, m.rod_mass))
        st2 = State(np.vstack([st.x, pos]), np.vstack([st.v, np.zeros(m.dim)]), st.eps_p, st.t)
        self._apply("add_particle", new, st2, id=pid, pos=list(map(float, pos)))
        return new.n_particles - 1

    def rod_between(self, i, j):
        """Index of the rod joining particles i and j (either way round), else None."""
        n = self.model.rod_nodes
        hit = np.flatnonzero(((n[:, 0] == i) & (n[:, 1] == j)) | ((n[:, 0] == j) & (n[:, 1] == i)))
        return int(hit[0]) if len(hit) else None

    def add_rod(self, i, j, EA=None, rid=None, **props):
        self._not_on_frames("adding a rod")
        m, st = self.model, self.state()
        if i == j:
            raise CommandError("a rod needs two different particles")
        dup = self.rod_between(i, j)
        if dup is not None:
            raise CommandError(f"no rod added: {m.rod_ids[dup]} already joins "
                               f"{m.particle_ids[i]} and {m.particle_ids[j]}")
        d = st.x[j] - st.x[i]
        L0 = float(np.hypot(*d)) if m.dim == 2 else float(np.linalg.norm(d))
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
            tension_only=None if m.tension_only is None else np.append(m.tension_only, False),
            mass=lumped_mass(m.n_particles, m.own_mass, nodes, rod_mass))
        st2 = State(st.x, st.v, np.append(st.eps_p, 0.0), st.t)
        self._apply("add_rod", new, st2, id=rid, nodes=[m.particle_ids[i], m.particle_ids[j]])
        return new.n_rods - 1

    def delete(self, item):
        self._not_on_frames("deleting")
        kind, k = item
        m, st = self.model, self.state()
        if kind == "rod":
            keep = np.arange(m.n_rods) != k
            rods = rod_subset(m, keep)
            new = m.with_changes(**rods, mass=lumped_mass(m.n_particles, m.own_mass, rods["rod_nodes"],
                                                          rods["rod_mass"]))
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
                **rod_subset(m, keep_r, rod_nodes=nodes),
                mass=lumped_mass(int(keep_p.sum()), own, nodes, m.rod_mass[keep_r]),
                load_node=remap[m.load_node[keep_l]].astype(np.int32), load_force=m.load_force[keep_l],
                load_ramp=m.load_ramp[keep_l], load_sched_start=m.load_sched_start[keep_l],
                load_sched_len=m.load_sched_len[keep_l])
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
        self._drag_v = np.zeros(self.model.dim)   # [m/s], the hand's velocity at release
        sup = self.model.support.copy()
        sup[i] = True
        self.model = self.model.with_changes(support=sup)
        self.run.upload(self.model, self.state())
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
        self.run.upload(self.model, st)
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
        return scene_document(self.model, self.state(), self.integrator, self.precision,
                              self.effects if self.requested is not None else None, name)

    def save(self, path):
        """Write the scene (engine/session/commands_scene.py: read back by the loader first; CommandError
        and no file where it would refuse it)."""
        try:
            write_scene(path, self.scene_document())
        except SceneWriteError as e:
            raise CommandError(str(e)) from None
        self.log.append(("save", {"path": os.path.basename(path)}))


def loader_rule(key, value, place):
    """`value` checked as the scene loader checks rod property `key` (engine/model/scene.py), or
    CommandError with the loader's words."""
    try:
        return rod_prop(Ctx(None), key, value, place)
    except SceneError as e:
        raise CommandError(str(e).removeprefix("<scene>: ")) from None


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
