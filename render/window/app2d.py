"""The interactive GGUI window (`fpm view`) for 2D scenes: the lecture drawing plus an imgui
control panel; each input becomes an `engine.session.commands.Session` command on the live run.

The event loop is render/window/loop.py (shared with the 3D window, render/window/app3d.py), the
keys are the tables of render/window/keys.py (the panel's key help is made from them), the run
monitor is render/window/state.py. Each frame draws the lecture frame's geometry with GGUI canvas
primitives and its text as a layer rebuilt only when it changes (render/window/draw2d.py,
canvas.py); the panel is imgui (render/window/panel.py). Clicks on the panel never reach the
canvas (they are filtered by the panel rectangle). Simulated time follows the wall clock (× a
speed factor) as far as the machine keeps up.

Mouse: click a particle or rod to select it; drag a particle to move it (kinematic grab: it is
held at the cursor and released with the drag velocity). Build mode: click empty space to add a
particle (snapped to a 0.25 m grid within SNAP_PX pixels); click a particle to start a rod, then
particles one after the other to chain rods (empty space: a new particle joined to the chain);
right click, c or Esc ends the chain. `t` chooses what the next rods drawn are: rods (axial
only) or beams (they bend; rigid ends, EI by the edits' rule, docs/frames.md); a scene with beams
opens drawing beams. The status line says what the next click does.
"""
import dataclasses
import json
import os
import time

import numpy as np

from engine.session.commands import fresh_id
from engine.model.model import yielded
from render.frame import Camera, build_frame, colour_scale, drawn_positions, model_position, view_bounds
from render.overlay import draw_overlay
from render.software import draw_geometry

from render.window.draw2d import HIGHLIGHT, PANEL, SNAP_PX, LiveDrawing
from render.window.keys import TABLES, mode
from render.window.loop import guarded, press_key, run as run_loop
from render.window.panel import ControlPanel

LOAD_STEP = 1.1          # Up / Down: the load factor × / ÷ this
ZOOM_STEP = 1.25         # + / -: the view × / ÷ this
MEMBERS = {"rod": "bar", "beam": "beam"}   # build mode's choice (t) → the edits' kind (engine/model/edits.py)



class ViewerApp(LiveDrawing, ControlPanel):
    dim = 2

    def __init__(self, session, view, scene_name, size=(1280, 720), log_path=None, out_dir="."):
        self.s = session
        self.view = view
        self.name = scene_name
        self.W, self.H = size
        self.cw = int(self.W * PANEL[0])           # canvas width (left of the panel)
        self.log_path = log_path
        self.logged = 0
        self.out_dir = out_dir
        self.build_mode = session.model.n_particles == 0
        self.pending_rod = None
        self.member = "beam" if session.model.beams is not None and session.model.beams.is_beam.any() else "rod"
        self.message = ""
        self.fm = None                               # force-method summary for the panel
        self.fm_result = None
        self.fm_stage = None                         # None: live simulation; 0, 1, 2: a stage
        self.node_ids = False
        self.show_keys = False                       # the panel's key help (made from keys.py)
        self.cursor = None                           # last cursor position on the canvas [px]
        self.text_key, self.text_at, self.text_boxes = None, -1e9, np.zeros((0, 4))
        self.text_builds = 0
        self.text_cost = 0.0                         # [s] the last text layer rebuild
        self.timings = []                            # per frame: sim, geometry, text, panel, present [ms]
        self.stage_image = None
        self.closing = False                         # Esc: the loop closes the window after this frame
        self.shot_path = None                        # a screenshot the loop saves with the next frame
        self.canvas = self.prims = self.text = None  # the GGUI resources (open)
        from render.window.state import RunMonitor
        self.mon = RunMonitor(session)
        self._fit_camera()
        if log_path:
            open(log_path, "w").close()

    # -- layout -------------------------------------------------------------------------------
    def _fit_camera(self):
        m = self.s.model
        if m.n_particles:
            lo, hi = view_bounds(m)
            span = np.maximum(hi - lo, 1.0)
            c = (lo + hi) / 2
            lo, hi = c - 0.6 * span, c + 0.6 * span       # room to build and drag
        else:
            lo, hi = np.array([-1.0, -1.0]), np.array([11.0, 7.0])
        self.camera = Camera.fit(lo, hi, self.cw, self.H)
        self._scale_for = None
        self._colour_scale()

    def _colour_scale(self, seen=None):
        """F_max of the colour bar (render/scale.py's rule), recomputed when the structure or its
        loads change (a model without loads or yield values gets 1 kN rather than a scale of
        nothing), and raised as the frames' rule does once the run reaches more than it (`seen`,
        the largest |N| drawn: an impact, a dynamic overshoot), by at least 10 % at a time."""
        from render.scale import colour_scale_for
        m = self.s.model
        key = (m.n_rods, m.n_loads, m.load_force.tobytes(), m.yield_tension.tobytes(), m.gravity.tobytes())
        if key != self._scale_for:
            self._scale_for = key
            f = colour_scale(m, None)
            self.fmax = f if f > 1e-6 else 1e3
        if seen is not None and np.isfinite(seen) and seen > 1.1 * self.fmax:
            self.fmax = colour_scale_for(m, seen=seen)
        return self.fmax

    def to_world(self, cursor):
        """GGUI cursor (x, y in [0, 1], y up) → world metres."""
        px, py = cursor[0] * self.W, (1 - cursor[1]) * self.H
        c = self.camera
        return np.array([(px - c.ox) / c.scale, (c.oy - py) / c.scale])

    def in_panel(self, cursor):
        return cursor[0] >= PANEL[0]

    def drawn(self):
        """The particles where they are drawn [m], (n_particles, dim): the live positions with
        the displacements magnified by the view's scale."""
        return drawn_positions(self.s.model, self.s.state().x, self.view.scale)

    def layout_record(self):
        """Pixel positions of the particles and rod midpoints (for tests and logs)."""
        m = self.s.model
        P = self.camera.px(self.drawn())
        return {"particles": {pid: [float(P[i, 0]), float(P[i, 1])] for i, pid in enumerate(m.particle_ids)},
                "rods": {rid: [float((P[a, 0] + P[b, 0]) / 2), float((P[a, 1] + P[b, 1]) / 2)]
                         for rid, (a, b) in zip(m.rod_ids, m.rod_nodes)},
                "window": [self.W, self.H], "panel_x": PANEL[0] * self.W}

    # -- drawing ------------------------------------------------------------------------------
    def stage_frame(self):
        """Force-method mode: the chosen stage (0 original, 1 base + load, 2 base + X·unit)."""
        res, k = self.fm_result, self.fm_stage
        m = self.s.model
        stage = res.stages[k]
        state, d = stage.frame_state()
        X = res.X
        import copy
        view = copy.copy(self.view)
        # a magnification that shows the largest stage displacement at ~8% of the structure
        u_max = max(float(np.abs(st_.x - m.x0).max()) for st_ in res.stages[:2]) or 1e-9
        span = float(np.ptp(m.x0, axis=0).max()) or 1.0
        view.scale = float(10 ** np.floor(np.log10(0.08 * span / u_max)))
        view.title = [f"{res.redundant} (0): original structure", f"{res.redundant} (1): base + load",
                      f"{res.redundant} (2): base + X = {X / 1e3:.4g} kN"][k]
        fr = build_frame(stage.frame_model(m), state, d, view, self.camera, self.fmax, 0.0, effects=("loads",))
        fr.subtitle = ""
        return draw_overlay(draw_geometry(fr), fr)

    def frame_image(self):
        s = self.s
        if self.fm_result is not None and self.fm_stage is not None:
            return self.stage_frame()
        s.sim.refresh()
        st, d = s.state(), s.sim.derived()
        fr = build_frame(s.model, st, d, self.view, self.camera, self.fmax, s.sim.t,
                         effects=s.effects, yielded=yielded(s.model, d["rod_force"]) if s.model.n_rods else None)
        if s.selection is not None:
            kind, k = s.selection
            if kind == "rod" and k < len(fr.rods):
                p0, p1, rgb, w, halo = fr.rods[k]
                fr.ghost.append((p0, p1))
                fr.rods[k] = (p0, p1, HIGHLIGHT, w + 3, halo)
            elif kind == "particle" and k < s.model.n_particles:
                xd = drawn_positions(s.model, st.x, self.view.scale)[k]
                c = self.camera.px(xd)
                fr.discs.append((c, 9.0, HIGHLIGHT))
        fr.subtitle = f"t = {s.sim.t:.3f} s   {'running' if s.running else 'paused'}" + \
                      ("   BUILD" if self.build_mode else "")
        im = draw_overlay(draw_geometry(fr), fr)
        return im

    # -- build mode: what the next click does -----------------------------------------------------
    def status_line(self):
        m = self.s.model
        if not self.build_mode:
            return "click: select   drag a particle: move it   b: build mode"
        nxt = fresh_id(m.particle_ids, "N")
        if self.pending_rod is None or self.pending_rod >= m.n_particles:
            return f"click empty space: add particle {nxt}   a particle: start a {self.member} from it   a rod: select it"
        a = m.particle_ids[self.pending_rod]
        return f"{self.member} from {a}: click a particle, or empty space for new particle {nxt}; right click / c: stop"

    # -- input (the loop, render/window/loop.py, calls these; each runs guarded) ----------------
    def on_click(self, cursor, pan=False):
        """A left click at the GGUI cursor (x, y in [0, 1], y up); `pan` (shift held): 3D only."""
        return guarded(self, self.click, cursor, pan)

    def on_right_click(self, cursor):
        """Right click: ends the rod chain being drawn (3D: and starts a pan)."""
        return guarded(self, self.right_click, cursor)

    def on_drag(self, cursor):
        return guarded(self, self.drag_to, cursor)

    def end_drag(self):
        return guarded(self, self.release)

    def on_key(self, key):
        """A key press: its action in this mode's key table (render/window/keys.py)."""
        return press_key(self, key)

    def key_table(self):
        """The key table of the window's mode (2D or 3D, build mode or not)."""
        return TABLES[mode(self.dim, self.build_mode)]

    def click(self, cursor, pan=False):
        if self.in_panel(cursor):
            return
        p = self.to_world(cursor)
        s = self.s
        s.log.append(("click", {"px": [round(cursor[0] * self.W, 1), round((1 - cursor[1]) * self.H, 1)]}))
        self.message = ""
        item = self._pick_drawn(p, SNAP_PX / self.camera.scale)
        if self.build_mode:
            self._build_click(p, item)
        else:
            s.select(item)
            if item is not None and item[0] == "particle":
                s.grab_start(item[1])

    def right_click(self, cursor):
        self.end_chain()

    def _build_click(self, p, item):
        s = self.s
        pending = self.pending_rod
        if item is None or item[0] == "rod":
            if item is not None and pending is None:
                s.select(item)
                return
            i = s.add_particle(self._snap_world(p))
            if pending is not None:
                self.pending_rod = None
                self._add_member(pending, i)
                self.pending_rod = i
                self.message = f"added {s.model.particle_ids[i]} and {self._member_text(-1)}"
            else:
                self.message = f"added particle {s.model.particle_ids[i]}"
            s.select(("particle", i))
            return
        j = item[1]
        s.select(item)
        if pending is None:
            self.pending_rod = j
            self.message = f"rod from {s.model.particle_ids[j]}: click the other end"
        elif pending == j:
            self.pending_rod = None
            self.message = "rod chain ended"
        else:
            self.pending_rod = j            # the chain goes on from the clicked particle either way
            self._add_member(pending, j)
            self.message = (f"added {self._member_text(-1)} "
                            f"({s.model.particle_ids[pending]}-{s.model.particle_ids[j]})")

    def _add_member(self, i, j):
        """The member chosen with `t` from particle i to j (a beam: rigid ends, the edits' EI)."""
        return self.s.add_rod(i, j, kind=MEMBERS[self.member])

    def _member_text(self, r):
        m = self.s.model
        if m.beams is not None and m.beams.is_beam[r]:
            return f"beam {m.rod_ids[r]} (EI = {m.beams.EI[r]:.4g} N m2)"
        return f"rod {m.rod_ids[r]}"

    def end_chain(self):
        if self.pending_rod is not None:
            self.pending_rod = None
            self.message = "rod chain ended"
            self.s.log.append(("chain_end", {}))

    def _pick_drawn(self, p, tol):
        """Hit-test on the drawn (magnified) positions."""
        return self.s.pick(p, tol, positions=self.drawn())

    def drag_to(self, cursor):
        if self.s.grab is None:
            return
        i = self.s.grab[0]
        p = self.to_world(cursor)
        m = self.s.model
        # the drawing magnifies displacements: invert it for the model position
        self.s.grab_move(model_position(m, i, p, self.view.scale))

    def release(self):
        if self.s.grab is not None:
            self.s.grab_end()

    # -- the keys' actions (render/window/keys.py names them: do_<action>) ---------------------
    def do_run_pause(self):
        self.s.toggle_run()

    def do_step(self):
        self.s.run.step()

    def do_reset(self):
        self.s.reset()

    def do_load_up(self):
        self.s.set_load_factor(self.s.load_factor * LOAD_STEP)

    def do_load_down(self):
        self.s.set_load_factor(self.s.load_factor / LOAD_STEP)

    def do_zoom_in(self):
        self.zoom(ZOOM_STEP)

    def do_zoom_out(self):
        self.zoom(1 / ZOOM_STEP)

    def do_fit_view(self):
        self._fit_camera()
        self.s.log.append(("view", {"fit": True}))

    def do_labels(self):
        self.view.labels = not self.view.labels
        self.s.log.append(("labels", {"on": self.view.labels}))

    def do_node_ids(self):
        self.node_ids = not self.node_ids
        self.s.log.append(("node_ids", {"on": self.node_ids}))

    def do_build_mode(self):
        self.build_mode = not self.build_mode
        self.pending_rod = None
        self.s.log.append(("build_mode", {"on": self.build_mode}))

    def do_end_chain(self):
        self.end_chain()

    def do_next_member(self):
        """t: the next members drawn are rods or beams (the window's choice, not an edit)."""
        self.member = "beam" if self.member == "rod" else "rod"
        self.message = f"next member: {self.member}"
        self.s.log.append(("next_member", {"member": self.member}))

    def do_pin(self):
        """f: pin / unpin; a joint that turns with its beams goes pinned → clamped (rz) → free."""
        s = self.s
        if s.selection is None or s.selection[0] != "particle":
            self.message = "f pins a particle: select one first"
            return
        k = s.selection[1]
        m = s.model
        pinned = bool(m.support[k].all())
        if m.beams is not None and m.beams.rotation_dof(m)[k]:
            clamped = pinned and bool(m.beams.rz[k])
            s.set_support(k, [not clamped] * m.dim + [pinned and not clamped])
            self.message = f"{m.particle_ids[k]}: " + ("free" if clamped else "clamped" if pinned else "pinned")
        else:
            s.set_support(k, [not pinned] * m.dim)

    def do_delete(self):
        if self.s.selection is None:
            self.message = "nothing selected to delete"
            return
        self.pending_rod = None
        self.s.delete(self.s.selection)

    def do_undo(self):
        self.pending_rod = None
        self.s.undo()
        self._clamp_selection()

    def do_redo(self):
        self.pending_rod = None
        self.s.redo()
        self._clamp_selection()

    def do_screenshot(self):
        self.screenshot()

    def do_save(self):
        path = os.path.join(self.out_dir, "edited_scene.yaml")
        self.s.save(path)
        self.message = f"saved {path}"

    def do_escape(self):
        """Esc: ends the rod chain being drawn; with none, closes the window."""
        if self.pending_rod is not None:
            self.end_chain()
        else:
            self.closing = True

    def zoom(self, k):
        """The 2D view × k about the canvas centre (the drawing's pixels per metre)."""
        c = self.camera
        cx, cy = self.cw / 2, self.H / 2
        self.camera = dataclasses.replace(c, scale=c.scale * k, ox=cx - (cx - c.ox) * k, oy=cy - (cy - c.oy) * k)
        self.s.log.append(("view", {"scale": self.camera.scale}))

    def _clamp_selection(self):
        s = self.s
        if s.selection is not None:
            kind, k = s.selection
            if k >= (s.model.n_particles if kind == "particle" else s.model.n_rods):
                s.selection = None

    def screenshot(self, path=None):
        path = path or os.path.join(self.out_dir, f"fpm_view_{int(time.time())}.png")
        self.frame_image().save(path)
        self.s.log.append(("screenshot", {"path": os.path.basename(path)}))
        self.message = f"screenshot {path}"
        return path

    # -- loop ---------------------------------------------------------------------------------
    def write_log(self, extra=None):
        if not self.log_path:
            return
        with open(self.log_path, "a") as fh:
            for name, details in self.s.log[self.logged:]:
                fh.write(json.dumps({"event": name, **details}) + "\n")
            if extra:
                fh.write(json.dumps(extra) + "\n")
        self.logged = len(self.s.log)

    def draw_stage(self, canvas):
        """Force-method stages: a still Pillow frame, uploaded once per stage change."""
        if self.stage_image is None:
            im = self.stage_frame()
            full = np.full((self.H, self.W, 4), 255, np.uint8)
            full[:, : im.size[0], :3] = np.asarray(im)[:, : self.W]
            self.stage_image = np.ascontiguousarray(full[::-1].transpose(1, 0, 2))
        canvas.set_image(self.stage_image)

    # -- the window (render/window/loop.py runs it) ----------------------------------------------
    def run(self, exit_after=None, screenshot=None):
        import taichi as ti
        window = ti.ui.Window(f"FPM Studio - {self.name}", (self.W, self.H), vsync=False, show_window=True,
                              fps_limit=60)
        run_loop(self, window, exit_after=exit_after, screenshot=screenshot)

    def open(self, window):
        """The drawing's GGUI resources for `window` (the loop calls it once)."""
        from render.window.canvas import Prims, TextLayer
        self.canvas = window.get_canvas()
        self.prims = Prims(self.canvas, self.W, self.H)
        self.text = TextLayer(self.prims, self.cw, self.H)

    def draw(self, now):
        """One frame's drawing on the canvas; returns (geometry ms, text ms)."""
        self.canvas.set_background_color((1.0, 1.0, 1.0))
        if self.fm_result is not None and self.fm_stage is not None:
            t0 = time.perf_counter()
            self.draw_stage(self.canvas)
            return 1e3 * (time.perf_counter() - t0), 0.0
        return self.draw_live(self.prims, self.text, now)

    def exit_record(self):
        """What the log's exit record adds for this window."""
        return {}
