"""The interactive GGUI window (`fpm view`): the lecture drawing plus an imgui control panel;
an event handler turns input into `engine.commands.Session` commands on the live simulation.

Each frame draws the lecture frame's geometry with GGUI canvas primitives and its text as a
layer rebuilt only when it changes (`render/live.py`); the panel is imgui. Clicks on the panel never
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
import math
import os
import time

import numpy as np

from engine.commands import CommandError
from engine.result import yielded
from render.frame import GHOST, LOAD, NODE, REACTION, YIELD_HALO, Camera, build_frame, colour_scale, view_bounds
from render.overlay import draw_overlay
from render.software import draw_geometry

PANEL = (0.68, 0.0, 0.32, 1.0)   # imgui rectangle: x, y, width, height as window fractions
HIGHLIGHT = (0, 190, 215)        # selection: cyan, which no legend entry uses
ALARM = (225, 0, 225)            # rods a diagnosis names (magenta)
MECHANISM = (30, 30, 30)         # mechanism mode arrows
PREVIEW = (0, 150, 170)          # the rod being drawn
SNAP_PX = 14                     # pick / snap radius [px]
GRID = 0.25                      # build grid [m]
VECTOR_MIN = 400                 # above this many rods: array geometry, no rod labels


def _moved(slider, value):
    """imgui sliders hand back float32: only a change beyond float32 resolution is an edit."""
    return abs(slider - value) > 1e-6 * max(1.0, abs(value))


class ViewerApp:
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

    def _colour_scale(self):
        """F_max of the colour bar, recomputed when the structure or its loads change (a model
        without loads or yield values gets 1 kN rather than a scale of nothing)."""
        m = self.s.model
        key = (m.n_rods, m.n_loads, m.load_force.tobytes(), m.yield_tension.tobytes(), m.gravity.tobytes())
        if key != self._scale_for:
            self._scale_for = key
            f = colour_scale(m, None)
            self.fmax = f if f > 1e-6 else 1e3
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
                fr.rods[k] = (p0, p1, HIGHLIGHT, w + 3, halo)
            elif kind == "particle" and k < s.model.n_particles:
                xd = s.model.x0[k] + self.view.scale * (st.x[k] - s.model.x0[k])
                c = self.camera.px(xd)
                fr.discs.append((c, 9.0, HIGHLIGHT))
        fr.subtitle = f"t = {s.sim.t:.3f} s   {'running' if s.running else 'paused'}" + \
                      ("   BUILD" if self.build_mode else "")
        im = draw_overlay(draw_geometry(fr), fr)
        return im

    # -- live drawing (GGUI primitives, render/live.py) -----------------------------------------
    def _drawn_positions(self, st):
        m = self.s.model
        return m.x0 + self.view.scale * (st.x - m.x0)

    def draw_live(self, prims, text, now):
        """One frame on the GGUI canvas; returns (geometry ms, text ms)."""
        from render import live
        t0 = time.perf_counter()
        s, m, view = self.s, self.s.model, self.view
        s.sim.refresh()
        st, d = s.state(), s.sim.derived()
        yl = yielded(m, d["rod_force"]) if m.n_rods else None
        vector = m.n_rods > VECTOR_MIN
        self._colour_scale()
        # text costs Pillow time: at most TEXT_HZ rebuilds a second (half that while running), and
        # never more than a fifth of the wall time
        text_due = now - self.text_at >= max((1.0 / live.TEXT_HZ) * (2.0 if s.running else 1.0),
                                             5.0 * self.text_cost)
        labels = view.labels
        view.labels = labels and text_due and not vector
        try:
            fr = build_frame(m, st, d, view, self.camera, self.fmax, s.sim.t, effects=s.effects,
                             yielded=yl, vector=vector)
        finally:
            view.labels = labels
        P = self.camera.px(self._drawn_positions(st)) if m.n_particles else np.zeros((0, 2))
        # rods: ghost, halos, selection, rods
        if vector:
            a = fr.arrays
            p0, p1, col, wid, halo = a["p0"], a["p1"], a["colour"], a["width"], a["halo"]
            g0, g1 = a["ghost0"], a["ghost1"]
        else:
            p0 = np.array([r[0] for r in fr.rods]).reshape(-1, 2)
            p1 = np.array([r[1] for r in fr.rods]).reshape(-1, 2)
            col = np.array([r[2] for r in fr.rods], float).reshape(-1, 3)
            wid = np.array([r[3] for r in fr.rods], float)
            halo = np.array([r[4] for r in fr.rods], int)
            g0 = np.array([g[0] for g in fr.ghost]).reshape(-1, 2)
            g1 = np.array([g[1] for g in fr.ghost]).reshape(-1, 2)
        prims.lines("ghost", g0, g1, GHOST, 2) if len(g0) else prims.hide("ghost")
        marked = [r for r in self.mon.marked if r < len(p0)]
        if marked:
            prims.lines("alarm", p0[marked], p1[marked], ALARM, float(wid.max(initial=2)) + 14)
        for h, extra in ((2, 8), (1, 4)):
            k = halo == h
            key = f"halo{h}"
            if k.any():
                prims.lines(key, p0[k], p1[k], YIELD_HALO, float(wid[k].max()) + extra)
        sel = s.selection
        if sel is not None and sel[0] == "rod" and sel[1] < len(p0):
            r = sel[1]
            prims.lines("sel_rod", p0[[r]], p1[[r]], HIGHLIGHT, float(wid[r]) + 8)
        for k, w in enumerate(np.unique(wid)) if len(wid) else ():
            g = wid == w
            prims.lines(f"rods{k}", p0[g], p1[g], col[g], float(w))
        # supports, arrows, nodes
        tri, s0, s1, wc, wr = live.support_geometry(fr.supports)
        if len(tri):
            prims.triangles("sup_fill", tri, (255, 255, 255))
            prims.lines("sup_edge", s0, s1, NODE, 2)
        ap0, ap1, acol, atri, atcol = live.arrow_geometry(fr.arrows, 3)
        if len(ap0):
            prims.lines("arrows", ap0, ap1, acol, 3)
            prims.triangles("arrow_heads", atri, atcol)
        self._draw_mechanism(prims, P)
        if vector:
            a = fr.arrays
            if len(a["dots_c"]):
                prims.circles("dots", a["dots_c"], a["dots_r"], a["dots_col"])
        circ_c = [c for c, _, _ in fr.discs] + [c for c, _ in fr.nodes] + [c for c in wc]
        circ_r = [r + 1.5 for _, r, _ in fr.discs] + [r for _, r in fr.nodes] + list(wr)
        if sel is not None and sel[0] == "particle" and sel[1] < len(P):
            prims.circles("sel_node", P[[sel[1]]], 10.0, HIGHLIGHT)
        if circ_c:
            prims.circles("nodes", np.array(circ_c), np.array(circ_r), NODE)
        inner_c = [c for c, _, _ in fr.discs] + list(wc)
        inner_r = [r for _, r, _ in fr.discs] + [max(r - 2.0, 0.5) for r in wr]
        inner_col = [rgb for _, _, rgb in fr.discs] + [(255, 255, 255)] * len(wc)
        if inner_c:
            prims.circles("discs", np.array(inner_c), np.array(inner_r), np.array(inner_col, float))
        self._draw_build_aids(prims, P)
        if fr.colourbar:
            gt, gc, e0, e1, _items = live.colourbar_geometry(fr.colourbar[0], fr.colourbar[1], self.cw,
                                                             self.H, self._font_size())
            prims.triangles("cbar", gt, gc)
            prims.lines("cbar_edge", e0, e1, (60, 60, 60), 1.5)
        # the panel's backdrop: imgui's window is slightly transparent, rods flung past the canvas
        # edge must not show through it
        x0 = self.cw
        prims.triangles("panel_bg", live.boxes_to_triangles([(x0, 0, self.W, self.H)]), (15, 15, 15))
        t1 = time.perf_counter()
        if text_due:
            key = self._text_key(fr)
            if key != self.text_key:
                tb = time.perf_counter()
                self.text_boxes = text.build(self._text_items(fr, P), [])
                self.text_cost = time.perf_counter() - tb
                self.text_key, self.text_at = key, now
                self.text_builds += 1
        text.draw()
        t2 = time.perf_counter()
        return 1e3 * (t1 - t0), 1e3 * (t2 - t1)

    def _font_size(self):
        return max(11, int(round(min(self.cw, self.H) / 36)))

    def _text_key(self, fr):
        return (tuple((round(float(c[0])), round(float(c[1])), t) for c, t in fr.labels) if self.view.labels
                else None, fr.title, self._subtitle(), self.node_ids and self.s.state().x.round(3).tobytes(),
                tuple((round(float(a[1][0])), round(float(a[1][1])), a[3]) for a in fr.arrows),
                fr.colourbar, self.mon.message, self.status_line(), len(self.mon.check[1]), fr.legend)

    def _subtitle(self):
        s = self.s
        rt = self.mon.real_time_text().replace("×", "x")      # the canvas font may lack ×
        return f"t = {s.sim.t:.3f} s   {rt}" + ("   BUILD" if self.build_mode else "")

    def _text_items(self, fr, P):
        from render import live
        sz = self._font_size()
        big = int(sz * 1.35)
        dark = (20, 20, 20)
        items = [("text", (self.cw / 2, sz * 0.6 + big * 0.5), fr.title, dark, big, "c"),
                 ("text", (sz * 0.6, sz * 2.9), self._subtitle(), (60, 60, 60), sz - 4, "l")]
        if self.build_mode:
            items.append(("text", (sz * 0.6, sz * 3.9), self.status_line(), PREVIEW, sz - 4, "l"))
        if self.view.labels:
            items += [("boxed", c, t, (10, 10, 10), sz, "c") for c, t in fr.labels]
        for tail, head, rgb, txt, at_head in fr.arrows if len(fr.arrows) <= 24 else ():   # many: no values
            items.append(("text", live.arrow_text_spot(tail, head, txt, sz, at_head), txt, rgb, sz, "c"))
        if fr.colourbar:
            items += live.colourbar_geometry(fr.colourbar[0], fr.colourbar[1], self.cw, self.H, sz)[4]
        if self.node_ids:
            items += [("text", (p[0] + 9, p[1] - 12), pid, (70, 70, 70), sz - 3, "l")
                      for pid, p in zip(self.s.model.particle_ids, P)]
        y = self.H - sz * 1.0
        if self.view.scale != 1.0:       # the colour legend is in the panel (text costs pixels here)
            items.append(("text", (sz * 0.6, y), f"displacements x {self.view.scale:g}", (60, 60, 60), sz - 6, "l"))
            y -= 1.2 * sz
        msg = self.mon.message or (self.mon.check[0] if not self.mon.check[2] else "")
        if msg:
            import textwrap
            for line in reversed(textwrap.wrap(msg, 95)):
                items.append(("text", (sz * 0.6, y), line, (200, 0, 0), sz - 5, "l"))
                y -= sz * 0.9
        return items

    def _draw_mechanism(self, prims, P):
        """The first mechanism of the structure check as arrows (its mode, largest = 45 px)."""
        mechs = self.mon.check[1]
        if not mechs or self.s.running:
            prims.hide("mech")
            return
        _, _, mode = mechs[0]
        ids = self.s.model.particle_ids
        tails, heads = [], []
        for pid, (ux, uy) in mode.items():
            if pid in ids and math.hypot(ux, uy) > 0.05:
                c = P[ids.index(pid)]
                tails.append(c)
                heads.append(c + 45.0 * np.array([ux, -uy]))
        if tails:
            arrows = [(t, h, MECHANISM, "", True) for t, h in zip(tails, heads)]
            from render import live
            a0, a1, ac, at, atc = live.arrow_geometry(arrows, 2)
            prims.lines("mech", a0, a1, ac, 2)
            prims.triangles("mech_heads", at, atc)

    def _draw_build_aids(self, prims, P):
        """Build mode: the snap target under the cursor and the rod being drawn."""
        if not self.build_mode or self.cursor is None:
            return
        cur = np.asarray(self.cursor, float)
        tgt = self._snap_target(cur, P)
        if self.pending_rod is not None and self.pending_rod < len(P):
            end = P[tgt] if tgt is not None else self._snapped_px(cur)
            prims.lines("preview", P[[self.pending_rod]], end[None], PREVIEW, 3)
        if tgt is not None:
            prims.circles("snap", P[[tgt]], float(SNAP_PX), (200, 235, 240))
        else:
            prims.circles("snap", self._snapped_px(cur)[None], 4.0, PREVIEW)

    def _snap_target(self, cur_px, P):
        if not len(P):
            return None
        dd = np.hypot(*(P - cur_px).T)
        i = int(np.argmin(dd))
        return i if dd[i] <= SNAP_PX else None

    def _snap_world(self, p):
        """A new particle's position: the nearest grid point when it lies within the snap radius."""
        g = np.round(np.asarray(p) / GRID) * GRID
        return g if np.hypot(*(g - p)) * self.camera.scale <= SNAP_PX else np.asarray(p)

    def _snapped_px(self, cur_px):
        c = self.camera
        w = np.array([(cur_px[0] - c.ox) / c.scale, (c.oy - cur_px[1]) / c.scale])
        return c.px(self._snap_world(w))

    # -- build mode: what the next click does -----------------------------------------------------
    def status_line(self):
        s, m = self.s, self.s.model
        if not self.build_mode:
            return "click: select   drag a particle: move it   b: build mode"
        nxt = _next_id(m.particle_ids, "N")
        if self.pending_rod is None or self.pending_rod >= m.n_particles:
            return f"click empty space: add particle {nxt}   click a particle: start a rod from it"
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

    # -- panel --------------------------------------------------------------------------------
    def _wrapped(self, gui, text, width=52, color=None):
        import textwrap
        for line in textwrap.wrap(text, width) or [""]:
            gui.text(line, color=color) if color else gui.text(line)

    def panel(self, gui):
        s, mon = self.s, self.mon
        gui.begin("Controls", *PANEL)
        gui.text(f"{self.name}")
        self._wrapped(gui, f"t = {s.sim.t:.4f} s   " + (mon.real_time_text() if s.running else "paused (space)"),
                      color=(1.0, 0.8, 0.3) if mon.ratio < 0.95 and s.running else None)
        if gui.button("Run / pause"):
            s.toggle_run()
        if gui.button("Step"):
            s.step()
        if gui.button("Reset"):
            s.reset()
        if gui.button("Undo (z)"):
            self.on_key("z")
        if gui.button("Redo (y)"):
            self.on_key("y")
        sp = gui.slider_float("speed x", mon.speed, 0.01, 1.0)
        if _moved(sp, mon.speed):
            mon.speed = float(sp)
            s.log.append(("speed", {"speed": mon.speed}))
        fr = gui.slider_float("dt / stable dt", s.dt_fraction, 0.05, 1.2)
        if _moved(fr, s.dt_fraction):
            s.set_dt_fraction(fr)
        for line in mon.accuracy_text():
            gui.text(line)
        self.view.scale = gui.slider_float("disp. scale x", self.view.scale, 1.0, 500.0)
        self.view.labels = gui.checkbox("labels (kN)", self.view.labels)
        self.node_ids = gui.checkbox("node ids (i)", self.node_ids)
        b = gui.checkbox("build mode (b)", self.build_mode)
        if b != self.build_mode:
            self.on_key("b")
        if self.build_mode:
            self._wrapped(gui, self.status_line(), color=(0.4, 0.85, 0.95))
        if s.model.n_loads:
            lf = gui.slider_float("load factor", s.load_factor, 0.0, 3.0)
            if _moved(lf, s.load_factor):
                s.set_load_factor(lf)
        for name in ("gravity", "damping", "plasticity", "collisions"):
            on = name in s.effects
            new = gui.checkbox(f"effect: {name}", on)
            if new != on:
                s.set_effect(name, new)
        msg, mechs, stable = mon.structure()
        self._wrapped(gui, f"structure: {msg}", color=None if stable else (1.0, 0.55, 0.4))
        for kind, desc, _mode in mechs[:3]:
            self._wrapped(gui, f"  {kind}: {desc}" + ("  (arrows, when paused)" if _mode is mechs[0][2] else ""),
                          color=(1.0, 0.55, 0.4))
        if mon.message:
            self._wrapped(gui, mon.message, color=(1.0, 0.35, 0.35))
        if s.selection is not None:
            self.selection_panel(gui)
        if gui.button("Save scene (w)"):
            self.on_key("w")
        if self.message:
            self._wrapped(gui, self.message, color=(1.0, 0.9, 0.5))
        gui.text("red tension, blue compression, grey ~0,", color=(0.95, 0.55, 0.55))
        gui.text("orange halo yielding (thin: has yielded), green loads,", color=(1.0, 0.65, 0.2))
        gui.text("purple reactions, cyan selected, magenta diagnosis", color=(0.3, 0.85, 0.95))
        gui.end()

    def selection_panel(self, gui):
        s = self.s
        kind, k = s.selection
        m = s.model
        unit = self.view.force_unit
        if kind == "rod" and k < m.n_rods:
            d = s.sim.derived()
            ends = f"{m.particle_ids[m.rod_nodes[k, 0]]}-{m.particle_ids[m.rod_nodes[k, 1]]}"
            gui.text(f"rod {m.rod_ids[k]} ({ends}): N = {d['rod_force'][k] / 1e3:+.2f} kN")
            ea = float(m.EA[k])
            lg = gui.slider_float("EA (log scale)", math.log10(ea), 2.0, 12.0)
            gui.text(f"EA = {_eng(ea)}N")
            if _moved(lg, math.log10(ea)):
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
            R = s.sim.derived()["reaction"][k]
            gui.text(f"particle {m.particle_ids[k]}")
            if m.support[k].any():
                gui.text(f"R = ({R[0] / 1e3:+.2f}, {R[1] / 1e3:+.2f}) kN   |R| = {math.hypot(*R) / 1e3:.2f} kN")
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
            for line in self.fm:
                gui.text(line)
        if self.fm_result is not None:
            show = gui.checkbox("show force-method stages", self.fm_stage is not None)
            if show:
                k = gui.slider_int("stage 0 / 1 / 2", self.fm_stage or 0, 0, 2)
                if k != self.fm_stage:
                    self.fm_stage = k
                    self.stage_image = None
                    self.s.log.append(("force_method_stage", {"stage": k}))
            else:
                self.fm_stage = None
        _ = unit

    def run_force_method(self, redundant):
        from engine.force_method import ForceMethodError, force_method
        try:
            res = force_method(self.s.model, redundant)
            self.fm_result, self.fm_stage, self.stage_image = res, 0, None
            d = res["delta"]
            self.fm = [f"force method, redundant {redundant}:",
                       f"  D0 = {d['0']:.4g} m   D1 = {d['1']:.4g} m",
                       f"  D2 = {d['2']:.4g} m/N",
                       f"  X = {res['X'] / 1e3:.2f} kN (exact {res['X_exact'] / 1e3:.2f} kN)"]
            self.s.log.append(("force_method", {"redundant": redundant, "X": res["X"], "X_exact": res["X_exact"]}))
        except ForceMethodError as e:
            import textwrap
            self.fm = textwrap.wrap(str(e), 52)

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


def _next_id(ids, prefix):
    taken = set(ids)
    k = len(ids) + 1
    while f"{prefix}{k}" in taken:
        k += 1
    return f"{prefix}{k}"


def _eng(v):
    """1.6464e8 → '164.6 M' (engineering prefixes for a panel readout)."""
    for p, f in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(v) >= f:
            return f"{v / f:.4g} {p}"
    return f"{v:.4g} "
