"""Live edits on a running simulation: the command layer behind `fpm view` (and its tests).

A `Session` owns the model (plain NumPy) and its edits with undo/redo; it runs through a
`RunControl` (engine/session/commands_run.py: the cached Taichi simulations, run/pause, substeps, dt) and
saves through the scene writer (engine/session/commands_scene.py, checked by the loader). Each edit is a
command: it snapshots (model, state) for undo, makes the new model with a Model → Model edit
(engine/model/edits.py: the one builder, no Taichi), carries the state along, and hands the
model to the simulation: the change takes effect in the next step. Rod values are checked by
the loader's own rule (engine/model/scene.py). Running, pausing, substeps and the dt fraction
are `session.run`'s (RunControl); `sim`, `running` and `state()` stay here as the window's
shorthand. Dragging is a
kinematic grab: the grabbed particle is held at the cursor (both components restrained while
held; its reaction is the force the hand applies) and released with the drag velocity.
On a frame the edits carry the rotational state (θ, ω per particle, βp per rod) row by row
(`Session._carried`); `add_rod(..., kind="beam")` draws a beam (docs/frames.md).
"""
from __future__ import annotations

import math
import os

import numpy as np

from engine.session.commands_run import RunControl
from engine.session.commands_scene import SceneWriteError, scene_document, write_scene
from engine.model import edits
from engine.model.edits import EditError, fresh_id, loader_rule  # noqa: F401 (the window's names)
from engine.model.effects import infer_effects
from engine.model.beams import end_rotations
from engine.model.model import Model, State, new_rotation_state, row_norm

CommandError = EditError     # an edit that cannot be applied (shown to the user, nothing changed)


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
        self._initial = (model, model.state(), self.base_load_force.copy())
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

    def reset(self):
        self.undo_stack.append(self._snapshot())
        self.model, st = self._initial[0], self._initial[1].copy()
        self.load_factor, self.base_load_force = 1.0, self._initial[2].copy()   # the scene's loads
        self._make_sim(st)
        self.sim.reset_ledgers()
        self.log.append(("reset", {}))

    def set_dt_fraction(self, fraction):
        """dt = fraction × the stable limit (above 1 the explicit step diverges: the paper's lesson)."""
        self.run.set_dt_fraction(fraction, self.model, self.effects, self.state())
        self.log.append(("dt_fraction", {"fraction": self.run.dt_fraction, "dt": self.sim.dt}))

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
        """Rod r's `key` to `value`, checked by the loader's rule (engine/model/edits.py `set_rod`)."""
        new = edits.set_rod(self.model, r, key, value)
        self._apply("set_rod", new, rod=self.model.rod_ids[r], key=key, value=float(value))

    def set_particle(self, i, key, value):
        new = edits.set_particle(self.model, i, key, value)
        st = self._carried(new, self.state())        # support_rz on a truss: it becomes a frame
        st.v[new.support] = 0.0
        if st.rot is not None:
            st.rot["omega"][new.beams.rz] = 0.0
        self._apply("set_particle", new, st, particle=self.model.particle_ids[i], key=key, value=value)

    def set_support(self, i, restrained):
        """Restrain (True) or free each component of particle i in one undoable step."""
        new = edits.set_support(self.model, i, restrained)
        st = self._carried(new, self.state())        # rz on a truss: it becomes a frame
        st.v[new.support] = 0.0
        if st.rot is not None:
            st.rot["omega"][new.beams.rz] = 0.0
        self._apply("support", new, st, particle=self.model.particle_ids[i],
                    support=[c for c, r in zip("xyz", new.support[i]) if r]
                    + (["rz"] if new.beams is not None and new.beams.rz[i] else []))

    def _scaled(self, model):
        """`model` with every load at its base value × the load factor."""
        return edits.set_load_forces(model, self.base_load_force * self.load_factor)

    def set_load_factor(self, factor):
        """One slider for the paper's lesson: every load × factor (raise it until CD yields)."""
        self.load_factor = float(factor)
        self._apply("load_factor", self._scaled(self.model), factor=self.load_factor)

    def set_load(self, k, magnitude, angle_deg):
        """Load k to `magnitude` [N] at `angle_deg` from +x (the base value; the factor applies)."""
        a = math.radians(angle_deg)
        self._set_base(k, [magnitude * math.cos(a), magnitude * math.sin(a)])
        self._apply("set_load", self._scaled(self.model), load=k, magnitude=magnitude, angle=angle_deg)

    def set_load_force(self, k, force):
        """Load k to the vector `force` [N] (dim components; the base value, the factor applies)."""
        self._set_base(k, np.asarray(force, float).reshape(self.model.dim))
        self._apply("set_load", self._scaled(self.model), load=k,
                    force=[float(v) for v in self.base_load_force[k]])

    def _set_base(self, k, force):
        base = self.base_load_force.copy()
        base[k] = force
        self.base_load_force = base

    def add_load(self, i, force):
        """A load `force` [N] on particle i (the base value; the factor applies)."""
        new = edits.add_load(self.model, i, force)
        self.base_load_force = np.vstack([self.base_load_force, np.asarray(force, float).reshape(1, -1)])
        self._apply("add_load", self._scaled(new), node=self.model.particle_ids[i], force=list(map(float, force)))

    def remove_load(self, k):
        """Nodal load k taken away."""
        new = edits.remove_load(self.model, k)
        self.base_load_force = np.delete(self.base_load_force, k, axis=0)
        self._apply("remove_load", new, load=k, node=self.model.particle_ids[self.model.load_node[k]])

    def deck_path(self) -> list:
        """A path for "drive a load across" as ids (engine/model/edits.py `deck_path`)."""
        return [self.model.particle_ids[i] for i in edits.deck_path(self.model)]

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
            if isinstance(p, str) and p not in index:
                raise CommandError(f"unknown particle '{p}'")
            nodes.append(index[p] if isinstance(p, str) else int(p))
        t0 = self.sim.t if start is None else float(start)
        new = edits.add_moving_load(m, nodes, np.asarray(force, float).reshape(2), speed, start=t0)
        self._apply("drive_load", new, path=[m.particle_ids[i] for i in nodes],
                    force=[float(v) for v in new.move_force[-1]], speed=float(speed), start=t0)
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
    def _carried(self, new, st, keep_p=None, keep_r=None, x=None, v=None, eps_p=None, beam_rest=None):
        """`st` carried onto the edited model `new`: the particles `keep_p` and rods `keep_r` kept
        (bool masks of the old model's, default all), x/v/eps_p given or taken from `st`, and on a
        frame its rotational state with them: a new particle starts with θ = ω = 0, a new rod's
        plastic end rotations βp = 0, or for a new beam (`beam_rest`) its end rotations relative
        to its chord now, so it starts unbent as a new rod starts unstretched (its rest length
        the distance now); a truss that becomes a frame starts every rotation at 0, a frame that
        loses its last beam drops them (engine/model/model.py `State.rot`)."""
        keep_p = np.ones(self.model.n_particles, bool) if keep_p is None else keep_p
        keep_r = np.ones(self.model.n_rods, bool) if keep_r is None else keep_r
        x = st.x[keep_p] if x is None else x
        v = st.v[keep_p] if v is None else v
        eps_p = st.eps_p[keep_r] if eps_p is None else eps_p
        rot = None
        if new.beams is not None:
            old = st.rot if st.rot is not None else new_rotation_state(self.model)
            grow = lambda a, n, shape=(): np.concatenate([a, np.zeros((n - len(a),) + shape)])
            rot = {"theta": grow(old["theta"][keep_p], new.n_particles),
                   "omega": grow(old["omega"][keep_p], new.n_particles),
                   "beta_p": grow(np.asarray(old["beta_p"]).reshape(-1, 2)[keep_r], new.n_rods, (2,))}
            if beam_rest is not None:
                r = beam_rest
                rot["beta_p"][r] = end_rotations(new.x0, x, rot["theta"], new.rod_nodes[[r]])[0]
        return State(x, v, eps_p, st.t, rot)

    def add_particle(self, pos, mass=1.0, pid=None):
        new = edits.add_particle(self.model, pos, mass, pid)
        st = self.state()
        st2 = self._carried(new, st, x=np.vstack([st.x, new.x0[-1]]), v=np.vstack([st.v, np.zeros(new.dim)]))
        self._apply("add_particle", new, st2, id=new.particle_ids[-1], pos=list(map(float, pos)))
        return new.n_particles - 1

    def rod_between(self, i, j):
        """Index of the rod joining particles i and j (either way round), else None."""
        return edits.rod_between(self.model, i, j)

    def add_rod(self, i, j, EA=None, rid=None, kind="bar", **props):
        """A rod from i to j, its rest length their distance now (engine/model/edits.py `add_rod`):
        `kind` "bar" (axial only) or "beam" (it bends: `EI`, `release`, `plastic_moment` among
        `props`; defaults and the truss that becomes a frame there). A beam starts unbent."""
        m, st = self.model, self.state()
        new = edits.add_rod(m, i, j, EA=EA, rid=rid, x=st.x, kind=kind, **props)
        beam = new.beams is not None and bool(new.beams.is_beam[-1])
        st2 = self._carried(new, st, eps_p=np.append(st.eps_p, 0.0), beam_rest=new.n_rods - 1 if beam else None)
        self._apply("add_rod", new, st2, id=new.rod_ids[-1], nodes=[m.particle_ids[i], m.particle_ids[j]],
                    kind=kind)
        return new.n_rods - 1

    def delete(self, item):
        kind, k = item
        m, st = self.model, self.state()
        if kind == "rod":
            new = edits.delete_rod(m, k)
            st2 = self._carried(new, st, keep_r=np.arange(m.n_rods) != k)
            name = m.rod_ids[k]
        else:
            new = edits.delete_particle(m, k)
            keep_p = np.arange(m.n_particles) != k
            keep_r = ~(m.rod_nodes == k).any(axis=1)
            st2 = self._carried(new, st, keep_p=keep_p, keep_r=keep_r)
            self.base_load_force = self.base_load_force[m.load_node != k]
            name = m.particle_ids[k]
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
