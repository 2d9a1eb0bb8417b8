"""The interactive GGUI window (`fpm view`): the lecture drawing plus an imgui control panel;
an event handler turns input into `engine.commands.Session` commands on the live simulation.

The frame is drawn by the same Pillow renderer as the lecture animations (labels, arrows and the
colour bar need text, which the GGUI canvas lacks) and shown with `canvas.set_image`; the panel
is imgui. Clicks on the panel never reach the canvas (they are filtered by the panel rectangle).

Mouse: click a particle or rod to select it; drag a particle to move it (kinematic grab: it is
held at the cursor and released with the drag velocity); in build mode click empty space to add
a particle and click two particles one after the other to join them with a rod.
Keys: space run/pause, s step, r reset, l labels, b build mode, x/Delete delete selection,
z undo, y redo, Up / Down (or + / −) load factor × 1.1 / ÷ 1.1, p screenshot, w save scene,
Esc quit.
"""
import json
import math
import os
import time

import numpy as np
from PIL import Image

from engine.commands import CommandError
from engine.result import yielded
from render.frame import Camera, build_frame, colour_scale, view_bounds
from render.overlay import draw_overlay
from render.software import draw_geometry

PANEL = (0.68, 0.0, 0.32, 1.0)   # imgui rectangle: x, y, width, height as window fractions


def _moved(slider, value):
    """imgui sliders hand back float32: only a change beyond float32 resolution is an edit."""
    return abs(slider - value) > 1e-6 * max(1.0, abs(value))


class ViewerApp:
    def __init__(self, session, view, scene_name, size=(1200, 720), log_path=None, out_dir="."):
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
            lo, hi = c - 0.75 * span, c + 0.75 * span     # room to build and drag
        else:
            lo, hi = np.array([-1.0, -1.0]), np.array([11.0, 7.0])
        self.camera = Camera.fit(lo, hi, self.cw, self.H)
        self.fmax = colour_scale(m, None)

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
        xd = m.x0 + self.view.scale * (st.x - m.x0)
        P = self.camera.px(xd)
        return {"particles": {pid: [float(P[i, 0]), float(P[i, 1])] for i, pid in enumerate(m.particle_ids)},
                "rods": {rid: [float((P[a, 0] + P[b, 0]) / 2), float((P[a, 1] + P[b, 1]) / 2)]
                         for rid, (a, b) in zip(m.rod_ids, m.rod_nodes)},
                "window": [self.W, self.H], "panel_x": PANEL[0] * self.W}

    # -- drawing ------------------------------------------------------------------------------
    def stage_frame(self):
        """Force-method mode: the chosen stage (0 original, 1 base + load, 2 base + X·unit)."""
        from engine.force_method import _loads, _stage_model, _unit_action
        from engine.model import State
        res, k = self.fm_result, self.fm_stage
        m = self.s.model
        s0, s1, s2 = res["_stages"]
        X = res["X"]
        rods, sup = (np.arange(m.n_rods), m.support) if k == 0 else (res["_base_rods"], res["_base_support"])
        F = _unit_action(m, res["_kind"], res["_which"]) * X if k == 2 else _loads(m)
        stage, f = (s0, s1, s2)[k], (1.0, 1.0, X)[k]
        sm = _stage_model(m, rods, sup, F)
        x = m.x0 + (stage["x"] - m.x0) * f
        d = {"rod_force": stage["N"][rods] * f, "reaction": stage["R"] * f}
        import copy
        view = copy.copy(self.view)
        # a magnification that shows the largest stage displacement at ~8% of the structure
        u_max = max(float(np.abs(st_["x"] - m.x0).max()) for st_ in (s0, s1)) or 1e-9
        span = float(np.ptp(m.x0, axis=0).max()) or 1.0
        view.scale = float(10 ** np.floor(np.log10(0.08 * span / u_max)))
        view.title = [f"{res['redundant']} (0): original structure", f"{res['redundant']} (1): base + load",
                      f"{res['redundant']} (2): base + X = {X / 1e3:.4g} kN"][k]
        fr = build_frame(sm, State(x, np.zeros_like(x), np.zeros(len(rods)), 0.0), d, view,
                         self.camera, self.fmax, 0.0, effects=("loads",))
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
                fr.rods[k] = (p0, p1, (30, 200, 60), w + 3, halo)
            elif kind == "particle" and k < s.model.n_particles:
                xd = s.model.x0[k] + self.view.scale * (st.x[k] - s.model.x0[k])
                c = self.camera.px(xd)
                fr.discs.append((c, 9.0, (30, 200, 60)))
        fr.subtitle = f"t = {s.sim.t:.3f} s   {'running' if s.running else 'paused'}" + \
                      ("   BUILD" if self.build_mode else "")
        im = draw_overlay(draw_geometry(fr), fr)
        return im

    def _show(self, canvas, im):
        full = Image.new("RGB", (self.W, self.H), (40, 40, 40))
        full.paste(im, (0, 0))
        arr = np.asarray(full, np.float32) / 255.0          # (H, W, 3), top row first
        canvas.set_image(np.ascontiguousarray(np.transpose(arr[::-1], (1, 0, 2))))
        self.last_image = full

    # -- input --------------------------------------------------------------------------------
    def on_click(self, cursor):
        if self.in_panel(cursor):
            return
        p = self.to_world(cursor)
        tol = 12.0 / self.camera.scale
        s = self.s
        # hit-test on the drawn (magnified) positions: convert the pick to model space
        item = self._pick_drawn(p, tol)
        try:
            if self.build_mode:
                if item is None:
                    i = s.add_particle(p)
                    self.pending_rod = None
                    s.select(("particle", i))
                elif item[0] == "particle":
                    if self.pending_rod is not None and self.pending_rod != item[1]:
                        s.add_rod(self.pending_rod, item[1])
                        self.pending_rod = None
                    else:
                        self.pending_rod = item[1]
                    s.select(item)
                else:
                    s.select(item)
            else:
                s.select(item)
                if item is not None and item[0] == "particle":
                    s.grab_start(item[1])
        except CommandError as e:
            self.message = str(e)

    def _pick_drawn(self, p, tol):
        """Hit-test on the drawn (magnified) positions."""
        m = self.s.model
        return self.s.pick(p, tol, positions=m.x0 + self.view.scale * (self.s.state().x - m.x0))

    def on_drag(self, cursor):
        if self.s.grab is None:
            return
        i = self.s.grab[0]
        p = self.to_world(cursor)
        m = self.s.model
        # the drawing magnifies displacements: invert it for the model position
        self.s.grab_move(m.x0[i] + (p - m.x0[i]) / self.view.scale)

    def on_key(self, key):
        s = self.s
        try:
            if key == " ":
                s.toggle_run()
            elif key == "s":
                s.step()
            elif key == "r":
                s.reset()
            elif key == "l":
                self.view.labels = not self.view.labels
                s.log.append(("labels", {"on": self.view.labels}))
            elif key == "b":
                self.build_mode = not self.build_mode
                self.pending_rod = None
                s.log.append(("build_mode", {"on": self.build_mode}))
            elif key in ("x", "Delete", "BackSpace") and s.selection is not None:
                s.delete(s.selection)
            elif key == "z":
                s.undo()
            elif key == "y":
                s.redo()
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

    def screenshot(self, path=None):
        path = path or os.path.join(self.out_dir, f"fpm_view_{int(time.time())}.png")
        self.frame_image().save(path)
        self.s.log.append(("screenshot", {"path": os.path.basename(path)}))
        self.message = f"screenshot {path}"
        return path

    # -- panel --------------------------------------------------------------------------------
    def panel(self, gui):
        s = self.s
        gui.begin("Controls", *PANEL)
        gui.text(f"{self.name}")
        gui.text(f"t = {s.sim.t:.4f} s   dt = {s.sim.dt:.3g} s")
        gui.text("running" if s.running else "paused (space)")
        if gui.button("Run / pause"):
            s.toggle_run()
        if gui.button("Step"):
            s.step()
        if gui.button("Reset"):
            s.reset()
        if gui.button("Undo"):
            s.undo()
        if gui.button("Redo"):
            s.redo()
        sub = gui.slider_int("substeps / frame", s.substeps, 1, 2000)
        if sub != s.substeps:
            s.set_substeps(sub)
        self.view.scale = gui.slider_float("displacement scale", self.view.scale, 1.0, 500.0)
        self.view.labels = gui.checkbox("labels (kN)", self.view.labels)
        self.build_mode = gui.checkbox("build mode (click: add)", self.build_mode)
        if s.model.n_loads:
            lf = gui.slider_float("load factor", s.load_factor, 0.0, 3.0)
            if _moved(lf, s.load_factor):
                s.set_load_factor(lf)
        gui.text("effects:")
        for name in ("gravity", "damping", "plasticity", "collisions"):
            on = name in s.effects
            new = gui.checkbox(name, on)
            if new != on:
                s.set_effect(name, new)
        if s.selection is not None:
            self.selection_panel(gui)
        if gui.button("Save scene (w)"):
            self.on_key("w")
        if gui.button("Screenshot (p)"):
            self.screenshot()
        if self.message:
            gui.text(self.message[:60])
        gui.end()

    def selection_panel(self, gui):
        s = self.s
        kind, k = s.selection
        m = s.model
        if kind == "rod" and k < m.n_rods:
            d = s.sim.derived()
            gui.text(f"rod {m.rod_ids[k]}: N = {d['rod_force'][k] / 1e3:+.2f} kN")
            lg = gui.slider_float("log10 EA [N]", math.log10(m.EA[k]), 2.0, 12.0)
            if _moved(lg, math.log10(m.EA[k])):
                s.set_rod(k, "EA", 10 ** lg)
            for key, label in (("yield_tension", "yield tension kN"), ("yield_compression", "yield compr. kN")):
                cur = getattr(m, key)[k]
                cur_kn = cur / 1e3 if np.isfinite(cur) else 0.0
                new = gui.slider_float(label, cur_kn, 0.0, max(1000.0, 2 * cur_kn))
                if _moved(new, cur_kn):
                    s.set_rod(k, key, new * 1e3)
            c = gui.slider_float("damping N s/m", float(m.damping[k]), 0.0, max(1e5, 2 * float(m.damping[k])))
            if _moved(c, m.damping[k]):
                s.set_rod(k, "damping", c)
            if gui.button("Force method: this rod"):
                self.run_force_method(f"rod:{m.rod_ids[k]}")
        elif kind == "particle" and k < m.n_particles:
            gui.text(f"particle {m.particle_ids[k]}: R = {s.sim.derived()['reaction'][k] / 1e3} kN"[:60])
            mass = gui.slider_float("own mass kg", float(m.own_mass[k]), 0.0, max(100.0, 2 * float(m.own_mass[k])))
            if _moved(mass, m.own_mass[k]):
                s.set_particle(k, "mass", mass)
            rad = gui.slider_float("radius m", float(m.radius[k]), 0.0, max(1.0, 2 * float(m.radius[k])))
            if _moved(rad, m.radius[k]):
                s.set_particle(k, "radius", rad)
            for c, key in (("x", "support_x"), ("y", "support_y")):
                on = bool(m.support[k, "xy".index(c)])
                new = gui.checkbox(f"support {c}", on)
                if new != on:
                    s.set_particle(k, key, new)
            loads = np.flatnonzero(m.load_node == k)
            if len(loads):                      # the particle's first load: magnitude and direction
                q = int(loads[0])
                fx, fy = s.base_load_force[q]
                mag, ang = math.hypot(fx, fy) / 1e3, math.degrees(math.atan2(fy, fx))
                new_mag = gui.slider_float("load kN", mag, 0.0, max(500.0, 2 * mag))
                new_ang = gui.slider_float("load angle deg", ang, -180.0, 180.0)
                if _moved(new_mag, mag) or _moved(new_ang, ang):
                    s.set_load(q, new_mag * 1e3, new_ang)
            if gui.button("Add load 10 kN down"):
                s.add_load(k, [0.0, -1e4])
        if self.fm:
            gui.text(self.fm)
        if self.fm_result is not None:
            show = gui.checkbox("show force-method stages", self.fm_stage is not None)
            if show:
                k = gui.slider_int("stage 0 / 1 / 2", self.fm_stage or 0, 0, 2)
                if k != self.fm_stage:
                    self.fm_stage = k
                    self.s.log.append(("force_method_stage", {"stage": k}))
            else:
                self.fm_stage = None

    def run_force_method(self, redundant):
        from engine.force_method import ForceMethodError, force_method
        try:
            res = force_method(self.s.model, redundant)
            self.fm_result, self.fm_stage = res, 0
            d = res["delta"]
            self.fm = (f"{redundant}: D0={d['0']:.3g} D1={d['1']:.3g} D2={d['2']:.3g} m; "
                       f"X = {res['X'] / 1e3:.4g} kN (exact {res['X_exact'] / 1e3:.4g})")
            self.s.log.append(("force_method", {"redundant": redundant, "X": res["X"], "X_exact": res["X_exact"]}))
        except ForceMethodError as e:
            self.fm = str(e)[:120]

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

    def run(self, exit_after=None, screenshot=None):
        import taichi as ti
        window = ti.ui.Window(f"FPM Studio - {self.name}", (self.W, self.H), vsync=True, show_window=True)
        canvas = window.get_canvas()
        gui = window.get_gui()
        self.write_log({"event": "layout", **self.layout_record()})
        t_start = time.time()
        frames = 0
        while window.running:
            for e in window.get_events(ti.ui.PRESS):
                if e.key == ti.ui.LMB:
                    self.on_click(window.get_cursor_pos())
                elif e.key == ti.ui.ESCAPE:
                    window.running = False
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
            if self.s.grab is not None and window.is_pressed(ti.ui.LMB):
                self.on_drag(window.get_cursor_pos())
            self.s.frame()
            self._show(canvas, self.frame_image())
            self.panel(gui)
            last = exit_after is not None and time.time() - t_start > exit_after
            if last and screenshot:
                window.save_image(screenshot)      # the real window: frame + imgui panel
            window.show()
            frames += 1
            if frames % 10 == 0:
                self.write_log()
            if last:
                break
        self.write_log({"event": "exit", "frames": frames, "seconds": time.time() - t_start,
                        "t": self.s.sim.t, "layout": self.layout_record()})
