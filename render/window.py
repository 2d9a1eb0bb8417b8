"""The interactive GGUI window (`fpm view`): the lecture drawing plus an imgui control panel;
an event handler turns input into `engine.session.commands.Session` commands on the live simulation.

Each frame draws the lecture frame's geometry with GGUI canvas primitives and its text as a
layer rebuilt only when it changes (`render/window_draw.py`, `render/live.py`); the panel is imgui
(`render/window_panel.py`). Clicks on the panel never
reach the canvas (they are filtered by the panel rectangle). Simulated time follows the wall
clock (× a speed factor) as far as the machine keeps up (`render/window_state.py`).

Mouse: click a particle or rod to select it; drag a particle to move it (kinematic grab: it is
held at the cursor and released with the drag velocity). Build mode: click empty space to add a
particle (snapped to a 0.25 m grid within SNAP_PX pixels); click a particle to start a rod, then
particles one after the other to chain rods (empty space: a new particle joined to the chain);
right click (or c) ends the chain. The status line says what the next click does.
Keys: space run/pause, s step, r reset, l labels, i node ids, b build mode, f pin/unpin the
selected particle, x/Delete delete selection, z undo, y redo, Up / Down load factor × 1.1 / ÷ 1.1,
p screenshot, w save scene, Esc quit (or end a rod chain).
"""
import json
import os
import time

import numpy as np

from engine.session.commands import CommandError, fresh_id
from engine.model.model import yielded
from render.frame import (Camera, build_frame, can_touch, colour_scale, drawn_positions, live_contact_scale,
                          model_position, view_bounds)
from render.overlay import draw_overlay
from render.software import draw_geometry

from render.window_draw import HIGHLIGHT, PANEL, SNAP_PX, LiveDrawing
from render.window_panel import ControlPanel



class ViewerApp(LiveDrawing, ControlPanel):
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
        self.message = ""
        self.fm = None                               # force-method summary for the panel
        self.fm_result = None
        self.fm_stage = None                         # None: live simulation; 0, 1, 2: a stage
        self.node_ids = False
        self.cursor = None                           # last cursor position on the canvas [px]
        self.text_key, self.text_at, self.text_boxes = None, -1e9, np.zeros((0, 4))
        self.text_builds = 0
        self.text_cost = 0.0                         # [s] the last text layer rebuild
        self.timings = []                            # per frame: sim, geometry, text, panel, present [ms]
        self.stage_image = None
        from render.window_state import RunMonitor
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

    def layout_record(self):
        """Pixel positions of the particles and rod midpoints (for tests and logs)."""
        st = self.s.state()
        m = self.s.model
        xd = drawn_positions(m, st.x, self.view.scale)
        P = self.camera.px(xd)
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
            return f"click empty space: add particle {nxt}   a particle: start a rod from it   a rod: select it"
        a = m.particle_ids[self.pending_rod]
        return (f"rod from {a}: click a particle to join it, empty space: new particle {nxt} joined to {a}; "
                "right click / c: stop")

    # -- input --------------------------------------------------------------------------------
    def on_click(self, cursor):
        if self.in_panel(cursor):
            return
        p = self.to_world(cursor)
        s = self.s
        s.log.append(("click", {"px": [round(cursor[0] * self.W, 1), round((1 - cursor[1]) * self.H, 1)]}))
        self.message = ""
        item = self._pick_drawn(p, SNAP_PX / self.camera.scale)
        try:
            if self.build_mode:
                self._build_click(p, item)
            else:
                s.select(item)
                if item is not None and item[0] == "particle":
                    s.grab_start(item[1])
        except CommandError as e:
            self.message = str(e)
            s.log.append(("refused", {"message": str(e)}))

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
                s.add_rod(pending, i)
                self.pending_rod = i
                self.message = f"added {s.model.particle_ids[i]} and rod {s.model.rod_ids[-1]}"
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
            s.add_rod(pending, j)
            self.message = f"added rod {s.model.rod_ids[-1]} ({s.model.particle_ids[pending]}-{s.model.particle_ids[j]})"

    def end_chain(self):
        if self.pending_rod is not None:
            self.pending_rod = None
            self.message = "rod chain ended"
            self.s.log.append(("chain_end", {}))

    def _pick_drawn(self, p, tol):
        """Hit-test on the drawn (magnified) positions."""
        m = self.s.model
        return self.s.pick(p, tol, positions=drawn_positions(m, self.s.state().x, self.view.scale))

    def on_drag(self, cursor):
        if self.s.grab is None:
            return
        i = self.s.grab[0]
        p = self.to_world(cursor)
        m = self.s.model
        # the drawing magnifies displacements: invert it for the model position
        self.s.grab_move(model_position(m, i, p, self.view.scale))

    def on_key(self, key):
        s = self.s
        try:
            if key == " ":
                s.toggle_run()
            elif key == "s":
                s.run.step()
            elif key == "r":
                s.reset()
            elif key == "l":
                self.view.labels = not self.view.labels
                s.log.append(("labels", {"on": self.view.labels}))
            elif key == "i":
                self.node_ids = not self.node_ids
                s.log.append(("node_ids", {"on": self.node_ids}))
            elif key == "b":
                self.build_mode = not self.build_mode
                self.pending_rod = None
                s.log.append(("build_mode", {"on": self.build_mode}))
            elif key == "c":
                self.end_chain()
            elif key == "f" and s.selection is not None and s.selection[0] == "particle":
                k = s.selection[1]
                s.set_support(k, [not s.model.support[k].all()] * 2)
            elif key in ("x", "Delete", "BackSpace") and s.selection is not None:
                self.pending_rod = None
                s.delete(s.selection)
            elif key == "z":
                self.pending_rod = None
                s.undo()
                self._clamp_selection()
            elif key == "y":
                self.pending_rod = None
                s.redo()
                self._clamp_selection()
            elif key in ("+", "=", "equal", "plus"):
                s.set_load_factor(s.load_factor * 1.1)
            elif key in ("-", "minus"):
                s.set_load_factor(s.load_factor / 1.1)
            elif key == "p":
                self.screenshot()
            elif key == "w":
                path = os.path.join(self.out_dir, "edited_scene.yaml")
                s.save(path)
                self.message = f"saved {path}"
            else:
                s.log.append(("key_ignored", {"key": str(key)}))
        except CommandError as e:
            self.message = str(e)
            s.log.append(("refused", {"message": str(e)}))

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

    def _draw_stage(self, canvas):
        """Force-method stages: a still Pillow frame, uploaded once per stage change."""
        if self.stage_image is None:
            im = self.stage_frame()
            full = np.full((self.H, self.W, 4), 255, np.uint8)
            full[:, : im.size[0], :3] = np.asarray(im)[:, : self.W]
            self.stage_image = np.ascontiguousarray(full[::-1].transpose(1, 0, 2))
        canvas.set_image(self.stage_image)

    def run(self, exit_after=None, screenshot=None):
        import taichi as ti
        from render.live import Prims, TextLayer
        window = ti.ui.Window(f"FPM Studio - {self.name}", (self.W, self.H), vsync=False, show_window=True,
                              fps_limit=60)
        canvas = window.get_canvas()
        gui = window.get_gui()
        prims = Prims(canvas, self.W, self.H)
        text = TextLayer(prims, self.cw, self.H)
        self.write_log({"event": "layout", **self.layout_record()})
        t_start = last = time.perf_counter()
        frames, closing = 0, False
        while window.running:
            t_frame = time.perf_counter()
            frame_dt, last = t_frame - last, t_frame
            for e in window.get_events(ti.ui.PRESS):
                if e.key == ti.ui.LMB:
                    self.on_click(window.get_cursor_pos())
                elif e.key == ti.ui.RMB:
                    self.end_chain()
                elif e.key == ti.ui.ESCAPE:
                    if self.build_mode and self.pending_rod is not None:
                        self.end_chain()
                    else:
                        closing = True
                elif e.key == ti.ui.SPACE:
                    self.on_key(" ")
                elif e.key == ti.ui.UP:
                    self.on_key("+")
                elif e.key == ti.ui.DOWN:
                    self.on_key("-")
                elif isinstance(e.key, str):
                    self.on_key(e.key)
            for e in window.get_events(ti.ui.RELEASE):
                if e.key == ti.ui.LMB and self.s.grab is not None:
                    self.s.grab_end()
            cur = window.get_cursor_pos()
            self.cursor = None if self.in_panel(cur) else (cur[0] * self.W, (1 - cur[1]) * self.H)
            if self.s.grab is not None and window.is_pressed(ti.ui.LMB):
                self.on_drag(cur)
            t0 = time.perf_counter()
            self.mon.advance(frame_dt if frames else 0.0)
            if self.mon.collapsed_now:           # magnified displacements of a mechanism leave the screen
                self.mon.collapsed_now = False
                if self.view.scale != 1.0:
                    self.view.scale = 1.0
                    self.message = "displacement scale set to 1 to show the collapse as it is"
            if self.view.scale > 1.0 and can_touch(self.s.model):      # a free body on the structure
                k, msg = live_contact_scale(self.s.model, self.view.scale, self.s.state().x)
                if msg:
                    self.view.scale, self.message = k, msg
            t1 = time.perf_counter()
            canvas.set_background_color((1.0, 1.0, 1.0))
            if self.fm_result is not None and self.fm_stage is not None:
                self._draw_stage(canvas)
                geo_ms, text_ms = 1e3 * (time.perf_counter() - t1), 0.0
            else:
                geo_ms, text_ms = self.draw_live(prims, text, t1)
            t2 = time.perf_counter()
            self.panel(gui)
            t3 = time.perf_counter()
            last_frame = closing or (exit_after is not None and t3 - t_start > exit_after)
            if last_frame and screenshot:
                window.save_image(screenshot)      # the real window: frame + imgui panel
            window.show()
            t4 = time.perf_counter()
            frames += 1
            if frames == 1:
                t_start = time.perf_counter()       # the first frame compiles kernels: not counted
            self.timings.append((1e3 * (t4 - t_frame), 1e3 * (t1 - t0), geo_ms, text_ms,
                                 1e3 * (t3 - t2), 1e3 * (t4 - t3)))
            if len(self.s.log) > self.logged:
                self.write_log()
            if last_frame:
                break
        seconds = max(time.perf_counter() - t_start, 1e-9)
        frames = max(frames - 1, 0)
        T = np.array(self.timings[1:] or self.timings)
        self.write_log({"event": "exit", "frames": frames, "seconds": seconds, "t": self.s.sim.t,
                        "real_time_ratio": self.mon.ratio, "text_pixels": text.pixels,
                        "median_ms": dict(zip(("frame", "simulation", "geometry", "text", "panel", "present"),
                                              map(float, np.median(T, axis=0)))),
                        "layout": self.layout_record()})
        med = np.median(T, axis=0)
        self.summary = (f"fpm view: {frames} frames in {seconds:.1f} s, {frames / seconds:.1f} fps "
                        f"(median frame {med[0]:.1f} ms: simulation {med[1]:.1f} ms, "
                        f"drawing {np.median(T[:, 2:].sum(axis=1)):.1f} ms)")
        self.detail = (f"fpm view: median per frame: geometry {med[2]:.1f} ms, text {med[3]:.1f} ms, "
                       f"panel {med[4]:.1f} ms, present {med[5]:.1f} ms; real time ×{self.mon.ratio:.2f}; "
                       f"frame p90 {np.percentile(T[:, 0], 90):.0f} ms, max {T[:, 0].max():.0f} ms, "
                       f"text rebuilds {self.text_builds}, first frame {self.timings[0][0]:.0f} ms")
