"""The interactive window for `dimension: 3` scenes (`fpm view` picks it by the model's dim): the
same Session, run monitor, imgui panel, event loop and key table rows as the 2D window
(render/window/app2d.py, panel.py, state.py, loop.py, keys.py), the structure drawn in a GGUI 3D
scene (render/window/draw3d.py) through an orbit camera (render/orbit.py), the title, colour bar
and messages as the 2D window's canvas text layer over it.

Mouse: click a particle (the nearest drawn particle within SNAP_PX pixels of the cursor: the
ray under the mouse) or a rod (within ROD_PX_PICK pixels of its drawn line) to select it; drag a
particle to move it in the view plane through it (kinematic grab, as in 2D). Drag on empty space
orbits; shift + drag or right drag pans. Keys: the 3D table of render/window/keys.py (the 2D keys
plus the camera turns: Left / Right the azimuth, PageUp / PageDown or q / e the elevation).
Build mode (b): clicks on empty space add particles on the horizontal work plane (through the
particle a rod is drawn from, else the selected one, else the lowest joints; snapped to the
0.25 m grid), particle clicks chain rods.
"""
import time
import warnings

import numpy as np

from engine.model.model import buckled, yielded
from render.frame import drawn_positions, model_position
from render.orbit import OrbitCamera
from render.window.app2d import ViewerApp
from render.window.draw2d import PANEL, SNAP_PX

ROD_PX_PICK = 6.0       # [px] a click this close to a drawn rod selects it
STEP_DEG = 10.0         # key turns
TITLE_PX = 70        # [px] kept clear at the top (title, subtitle) and bottom (messages) by the fit
LABELS_MAX = 30      # rod force labels (l) on structures up to this many rods
CBAR_INSET = 40      # [px] the colour bar's tick values stay left of the panel


class ViewerApp3D(ViewerApp):
    dim = 3

    def __init__(self, session, view, scene_name, size=(1280, 720), log_path=None, out_dir="."):
        self.drag = None                 # camera drag: ("orbit" | "pan", last cursor [px])
        super().__init__(session, view, scene_name, size=size, log_path=log_path, out_dir=out_dir)
        self.build_mode = False

    # -- camera ---------------------------------------------------------------------------------
    def _fit_camera(self):
        spec = self.view.camera3d or {}
        self.cam = OrbitCamera(self.W, self.H, self.cw, azimuth=float(spec.get("azimuth", 30.0)),
                               elevation=float(spec.get("elevation", 20.0)))
        m = self.s.model
        self.size = float(np.ptp(m.x0, axis=0).max()) if m.n_particles > 1 else 1.0
        sup = m.support.any(axis=1) if m.n_particles else np.zeros(0, bool)
        # room under the supports for the pin glyph and a reaction arrow pushing up into it
        feet = m.x0[sup] - np.array([0.0, 0.0, 0.3 * self.size])
        F = m.load_force.reshape(-1, 3)                  # and for the load arrows (0.15 × size long)
        tails = m.x0[m.load_node] - 0.17 * self.size * F / np.maximum(np.linalg.norm(F, axis=1), 1e-300)[:, None]
        self.cam.fit(np.vstack([m.x0, feet, tails]) if m.n_particles else np.zeros((1, 3)), band_px=TITLE_PX)
        if spec.get("distance"):
            self.cam.distance = float(spec["distance"])
        self.camera = None               # the 2D pixel camera: none in 3D
        self._scale_for = None
        self._colour_scale()

    def layout_record(self):
        m = self.s.model
        X = self.drawn()
        P, _ = self.cam.project(X) if m.n_particles else (np.zeros((0, 2)), None)
        return {"particles": {pid: [float(P[i, 0]), float(P[i, 1])] for i, pid in enumerate(m.particle_ids)},
                "rods": {rid: [float((P[a, 0] + P[b, 0]) / 2), float((P[a, 1] + P[b, 1]) / 2)]
                         for rid, (a, b) in zip(m.rod_ids, m.rod_nodes)},
                "window": [self.W, self.H], "panel_x": PANEL[0] * self.W, "camera": self.cam.state()}

    # -- picking: the ray under the cursor ---------------------------------------------------------
    def pick(self, px, py):
        """("particle", i): the drawn particle nearest the cursor within SNAP_PX (the nearer one to
        the eye among equally close ones), else ("rod", r) within ROD_PX_PICK, else None."""
        m = self.s.model
        if not m.n_particles:
            return None
        P, z = self.cam.project(self.drawn())
        d = np.hypot(P[:, 0] - px, P[:, 1] - py)
        near = np.flatnonzero((d <= SNAP_PX) & (z > 0))
        if len(near):
            return ("particle", int(near[np.lexsort((z[near], np.round(d[near])))][0]))
        if m.n_rods:
            a, b = P[m.rod_nodes[:, 0]], P[m.rod_nodes[:, 1]]
            ab = b - a
            c = np.array([px, py])
            t = np.clip(((c - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
            dr = np.hypot(*(a + t[:, None] * ab - c).T)
            r = int(np.argmin(dr))
            if dr[r] <= ROD_PX_PICK:
                return ("rod", r)
        return None

    # -- input (the loop calls the 2D window's guarded on_* entry points, which land here) ----------
    def click(self, cursor, pan=False):
        if self.in_panel(cursor):
            return
        px, py = cursor[0] * self.W, (1 - cursor[1]) * self.H
        s = self.s
        s.log.append(("click", {"px": [round(px, 1), round(py, 1)]}))
        self.message = ""
        item = None if pan else self.pick(px, py)
        if self.build_mode and not pan:
            p = self.work_point(px, py)
            if p is None and (item is None or item[0] == "rod"):
                self.message = "the work plane is edge-on or behind the eye here: orbit to see it from above"
                s.log.append(("refused", {"message": self.message}))
                return
            self._build_click(p, item)
            return
        if item is not None:
            s.select(item)
            if item[0] == "particle":
                s.grab_start(item[1])
            return
        if s.selection is not None and not pan:
            s.select(None)
        self.drag = ("pan" if pan else "orbit", (px, py))

    def right_click(self, cursor):
        """Ends the rod chain being drawn, as in 2D, and starts a pan drag."""
        self.end_chain()
        self.click(cursor, pan=True)

    # -- building on a work plane ------------------------------------------------------------------
    def _snap_world(self, p):
        return np.asarray(p, float)          # work_point has snapped it already

    def work_z(self):
        """The work plane z = const [m]: through the particle a rod is being drawn from, else the
        selected particle, else the structure's lowest joints."""
        m, s = self.s.model, self.s
        if self.pending_rod is not None and self.pending_rod < m.n_particles:
            return float(m.x0[self.pending_rod, 2])
        if s.selection is not None and s.selection[0] == "particle" and s.selection[1] < m.n_particles:
            return float(m.x0[s.selection[1], 2])
        return float(m.x0[:, 2].min()) if m.n_particles else 0.0

    def work_point(self, px, py):
        """The point of the work plane under the cursor (the ray through the pixel), snapped to the
        GRID when the grid point is within SNAP_PX on screen; None when the ray misses the plane."""
        from render.window.draw2d import GRID
        z0 = self.work_z()
        eye, _ = self.cam.eye_and_centre()
        ray = self.cam.view_plane_point(px, py, self.cam.target) - eye
        if abs(ray[2]) < 1e-9:
            return None
        t = (z0 - eye[2]) / ray[2]
        if t <= 0:
            return None
        p = eye + t * ray
        g = np.r_[np.round(p[:2] / GRID) * GRID, z0]
        gp, _ = self.cam.project(g)
        return g if np.hypot(gp[0, 0] - px, gp[0, 1] - py) <= SNAP_PX else p

    def drag_to(self, cursor):
        px, py = cursor[0] * self.W, (1 - cursor[1]) * self.H
        if self.s.grab is not None:
            i = self.s.grab[0]
            m = self.s.model
            p = self.cam.view_plane_point(px, py, self.drawn()[i])
            self.s.grab_move(model_position(m, i, p, self.view.scale))
            return
        if self.drag is None:
            return
        kind, (x0, y0) = self.drag
        dx, dy = px - x0, py - y0
        if dx or dy:
            (self.cam.pan if kind == "pan" else self.cam.orbit)(dx, dy)
            self.drag = (kind, (px, py))

    def release(self):
        if self.s.grab is not None:
            self.s.grab_end()
        if self.drag is not None:
            self.drag = None
            self._camera_moved()

    def _camera_moved(self):
        self.s.log.append(("camera", {**self.cam.state(), "particles": self.layout_record()["particles"]}))

    # -- the camera keys' actions (render/window/keys.py, CAMERA3D; the rest are the 2D window's) ----
    def _turn(self, d_azimuth, d_elevation):
        c = self.cam
        c.azimuth = (c.azimuth + d_azimuth) % 360.0
        c.orbit(0, d_elevation / 0.4)
        self._camera_moved()

    def do_turn_left(self):
        self._turn(-STEP_DEG, 0)

    def do_turn_right(self):
        self._turn(STEP_DEG, 0)

    def do_tilt_up(self):
        self._turn(0, STEP_DEG)

    def do_tilt_down(self):
        self._turn(0, -STEP_DEG)

    def zoom(self, k):
        """The view × k: the eye k times nearer the target."""
        self.cam.zoom(1 / k)
        self._camera_moved()

    def do_fit_view(self):
        self._fit_camera()
        self._camera_moved()

    def screenshot(self, path=None):
        import os
        self.shot_path = path or os.path.join(self.out_dir, f"fpm_view_{int(time.time())}.png")
        self.message = f"screenshot {self.shot_path}"
        return self.shot_path

    # -- drawing -------------------------------------------------------------------------------------
    def draw_scene(self, d):
        from render.window.draw3d import draw_structure
        s, m = self.s, self.s.model
        s.sim.refresh()
        st, der = s.state(), s.sim.derived()
        F = np.asarray(der["rod_force"]) if m.n_rods else np.zeros(0)
        xd = drawn_positions(m, st.x, self.view.scale)
        loads = m.external_force(s.sim.t, with_gravity=False) if (m.n_loads or m.n_moving) else None
        R = np.where(m.support, np.asarray(der["reaction"], float), 0.0) if m.support.any() else None
        draw_structure(d, m, xd, F, self._colour_scale(float(np.abs(F).max()) if len(F) else None), self.cam, self.size,
                       yielded=yielded(m, F) if m.n_rods else None, buckled=buckled(m, F) if m.n_rods else None,
                       selection=s.selection, marked=self.mon.marked, reactions=R, loads=loads,
                       plastic=s.sim.plastic_strain() != 0 if m.n_rods else None,
                       ghost=self.view.ghost and self.view.scale * float(np.abs(st.x - m.x0).max(initial=0)) > 0.002 * self.size)
        self._draw_mechanism3d(d, xd)
        if self.build_mode and self.pending_rod is not None and self.pending_rod < m.n_particles and self.cursor:
            p = self.work_point(*self.cursor)          # the rod being drawn, to the cursor's plane point
            if p is not None:
                d.lines("preview", xd[[self.pending_rod]], p[None], (0, 150, 170), 3.0)

    def _draw_mechanism3d(self, d, xd):
        mechs = self.mon.check[1]
        if not mechs or self.s.running:
            return
        from render.window.draw3d import arrows
        ids = self.s.model.particle_ids
        t, h = [], []
        for pid, u in mechs[0][2].items():
            u = np.asarray(u, float)
            u = u if len(u) == 3 else np.r_[u, 0.0]
            if pid in ids and np.linalg.norm(u) > 0.05:
                i = ids.index(pid)
                t.append(xd[i])
                h.append(xd[i] + 0.12 * self.size * u)
        if t:
            a0, a1 = arrows(t, h, 0.03 * self.size)
            d.lines("mech", a0, a1, (30, 30, 30), 2.5)

    def _text_items3d(self):
        import render.window.canvas as live
        sz = self._font_size()
        items = [("text", (self.cw / 2, sz * 0.6 + sz * 0.7), self.view.title or self.name, (20, 20, 20), int(sz * 1.35), "c"),
                 ("text", (sz * 0.6, sz * 2.9), self._subtitle(), (60, 60, 60), sz - 4, "l"),
                 ("text", (sz * 0.6, sz * 3.9), f"view from azimuth {self.cam.azimuth:.0f} deg, elevation "
                  f"{self.cam.elevation:.0f} deg   drag: orbit, shift/right drag: pan, +/-: zoom",
                  (90, 90, 90), sz - 5, "l")]
        if self.build_mode:
            import textwrap
            lines = textwrap.wrap(f"BUILD on the plane z = {self.work_z():g} m: " + self.status_line(), 80)
            items += [("text", (sz * 0.6, sz * (4.9 + 0.9 * k)), line, (0, 150, 170), sz - 5, "l")
                      for k, line in enumerate(lines)]
        m = self.s.model
        if m.n_rods:
            from render.scale import yield_marks
            items += live.colourbar_geometry(self.fmax, self.view.force_unit, self.cw - CBAR_INSET, self.H, sz,
                                             yield_marks(m, self.fmax))[4]
        if self.view.labels and 0 < m.n_rods <= LABELS_MAX:     # force values at the rod midpoints
            from render.frame import format_force
            P, _ = self.cam.project(self.drawn())
            F = self.s.sim.derived()["rod_force"]
            items += [("boxed", (P[a] + P[b]) / 2, format_force(F[r], self.view.force_unit), (10, 10, 10), sz - 4, "c")
                      for r, (a, b) in enumerate(m.rod_nodes)]
        if self.node_ids and m.n_particles:
            P, _ = self.cam.project(self.drawn())
            items += [("text", (p[0] + 9, p[1] - 12), pid, (70, 70, 70), sz - 3, "l")
                      for pid, p in zip(m.particle_ids, P)]
        y = self.H - sz
        if self.view.scale != 1.0:
            items.append(("text", (sz * 0.6, y), f"displacements x {self.view.scale:g}", (60, 60, 60), sz - 6, "l"))
            y -= 1.2 * sz
        msg = self.mon.message or (self.mon.check[0] if not self.mon.check[2] else "") or self.message
        if msg:
            import textwrap
            for line in reversed(textwrap.wrap(msg, 95)):
                items.append(("text", (sz * 0.6, y), line, (200, 0, 0), sz - 5, "l"))
                y -= sz * 0.9
        return items

    def draw_overlay2d(self, prims, text, now):
        """Colour bar, panel backdrop and the text layer on the canvas over the scene."""
        import render.window.canvas as live
        m = self.s.model
        if m.n_rods:
            gt, gc, e0, e1, _ = live.colourbar_geometry(self.fmax, self.view.force_unit, self.cw - CBAR_INSET,
                                                        self.H, self._font_size())
            prims.triangles("cbar", gt, gc)
            prims.lines("cbar_edge", e0, e1, (60, 60, 60), 1.5)
        prims.triangles("panel_bg", live.boxes_to_triangles([(self.cw, 0, self.W, self.H)]), (15, 15, 15))
        if now - self.text_at >= 1.0 / live.TEXT_HZ:
            items = self._text_items3d()
            key = tuple((round(float(xy[0])), round(float(xy[1])), t) for _, xy, t, *_ in items)
            if key != self.text_key:
                text.build(items, [])
                self.text_key, self.text_at = key, now
                self.text_builds += 1
        text.draw()

    # -- the window (render/window/loop.py runs it; ViewerApp.run opens it) ----------------------------
    def open(self, window):
        import taichi as ti
        from render.window.canvas import Prims, TextLayer
        from render.window.draw3d import Scene3D
        self.canvas = window.get_canvas()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            self.scene = ti.ui.Scene()        # per-field vertex buffers (see render/window/draw3d.py)
        self.tcam = ti.ui.Camera()
        self.scene_draw = Scene3D(ti, self.scene)
        self.prims = Prims(self.canvas, self.W, self.H)
        self.text = TextLayer(self.prims, self.cw, self.H)

    def draw(self, now):
        """The 3D scene, then the colour bar and the text layer over it; returns (scene ms,
        overlay ms)."""
        t0 = time.perf_counter()
        self.canvas.set_background_color((1.0, 1.0, 1.0))
        self.cam.apply(self.tcam)
        self.scene.set_camera(self.tcam)
        self.scene.ambient_light((0.85, 0.85, 0.85))
        eye, _ = self.cam.eye_and_centre()
        self.scene.point_light(tuple(map(float, eye)), (0.5, 0.5, 0.5))
        self.draw_scene(self.scene_draw)
        self.canvas.scene(self.scene)
        t1 = time.perf_counter()
        self.draw_overlay2d(self.prims, self.text, t1)
        return 1e3 * (t1 - t0), 1e3 * (time.perf_counter() - t1)

    def exit_record(self):
        return {"camera": self.cam.state()}
