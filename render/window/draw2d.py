"""The live frame of `fpm view` on the GGUI canvas (a mixin of `render.window.app2d.ViewerApp`):
the lecture frame's geometry as canvas primitives, its text as a layer rebuilt only when it
changes (`render/window/canvas.py`), and the build-mode aids (snap ring, the rod being drawn)."""
import math
import time

import numpy as np

from engine.model.model import buckled, yielded
from render.frame import BUCKLE_HALO, GHOST, NODE, YIELD_HALO, build_frame, drawn_positions

PANEL = (0.68, 0.0, 0.32, 1.0)   # imgui rectangle: x, y, width, height as window fractions
HIGHLIGHT = (0, 190, 215)        # selection: cyan, which no legend entry uses
ALARM = (225, 0, 225)            # rods a diagnosis names (magenta)
MECHANISM = (30, 30, 30)         # mechanism mode arrows
PREVIEW = (0, 150, 170)          # the rod being drawn
SNAP_PX = 14                     # pick / snap radius [px]
GRID = 0.25                      # build grid [m]
VECTOR_MIN = 400                 # above this many rods: array geometry, no rod labels


class LiveDrawing:
    # -- live drawing (GGUI primitives, render/window/canvas.py) -----------------------------------------
    def draw_live(self, prims, text, now):
        """One frame on the GGUI canvas; returns (geometry ms, text ms)."""
        import render.window.canvas as live
        t0 = time.perf_counter()
        s, m, view = self.s, self.s.model, self.view
        s.sim.refresh()
        st, d = s.state(), s.sim.derived()
        yl = yielded(m, d["rod_force"]) if m.n_rods else None
        bk = buckled(m, d["rod_force"]) if m.n_rods else None
        vector = m.n_rods > VECTOR_MIN
        self._colour_scale(float(np.abs(d["rod_force"]).max()) if m.n_rods else None)
        # text costs Pillow time: at most TEXT_HZ rebuilds a second (half that while running), and
        # never more than a fifth of the wall time
        text_due = now - self.text_at >= max((1.0 / live.TEXT_HZ) * (2.0 if s.running else 1.0),
                                             5.0 * self.text_cost)
        labels, ids = view.labels, view.node_ids
        view.labels = labels and text_due and not vector
        view.node_ids = bool(self.node_ids) and text_due      # placed with the labels (no overlap)
        try:
            fr = build_frame(m, st, d, view, self.camera, self.fmax, s.sim.t, effects=s.effects,
                             yielded=yl, buckled=bk, vector=vector)
        finally:
            view.labels, view.node_ids = labels, ids
        P = self.camera.px(drawn_positions(m, st.x, view.scale)) if m.n_particles else np.zeros((0, 2))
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
        for h, extra, rgb in ((3, 8, BUCKLE_HALO), (2, 8, YIELD_HALO), (1, 4, YIELD_HALO)):
            k = halo == h
            key = f"halo{h}"
            if k.any():
                prims.lines(key, p0[k], p1[k], rgb, float(wid[k].max()) + extra)
            else:
                prims.hide(key)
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
                self.text_boxes = text.build(self.text_items(fr, P), [])
                self.leaders = list(fr.leaders) if self.view.labels else []
                self.leaders_new = True
                self.text_cost = time.perf_counter() - tb
                self.text_key, self.text_at = key, now
                self.text_builds += 1
        leaders = getattr(self, "leaders", [])
        if leaders:           # thin lines from a rod label set off its rod to the rod (uploaded on change)
            if getattr(self, "leaders_new", False):
                prims.lines("leaders", np.array([a for a, _ in leaders], float),
                            np.array([b for _, b in leaders], float), (120, 120, 120), 1)
            else:
                prims.lines("leaders", None, None, None, 1, upload=False)
        else:
            prims.hide("leaders")
        self.leaders_new = False
        text.draw()
        t2 = time.perf_counter()
        return 1e3 * (t1 - t0), 1e3 * (t2 - t1)

    def _font_size(self):
        return max(11, int(round(min(self.cw, self.H) / 36)))

    def _text_key(self, fr):
        return (tuple((round(float(a[0])), round(float(a[1])), round(float(b[0])), round(float(b[1])), t)
                      for a, b, t, _ in fr.rod_labels) if self.view.labels else None, fr.title, self._subtitle(), self.node_ids and self.s.state().x.round(3).tobytes(),
                tuple((round(float(a[1][0])), round(float(a[1][1])), a[3]) for a in fr.arrows),
                fr.colourbar, self.mon.message, self.status_line(), len(self.mon.check[1]), fr.legend)

    def _subtitle(self):
        s = self.s
        rt = self.mon.real_time_text().replace("×", "x")      # the canvas font may lack ×
        return f"t = {s.sim.t:.3f} s   {rt}" + ("   BUILD" if self.build_mode else "")

    def text_items(self, fr, P):
        """The canvas text of frame `fr` (P: the particles' pixels): (kind, xy [px], text, rgb,
        size [px], anchor) with kind 'text' | 'boxed' (a rod label on a white box), anchor 'l' |
        'c' | 'r'; what render/window/canvas.py `TextLayer.build` draws."""
        import render.window.canvas as live
        sz = self._font_size()
        big = int(sz * 1.35)
        dark = (20, 20, 20)
        items = [("text", (self.cw / 2, sz * 0.6 + big * 0.5), fr.title, dark, big, "c"),
                 ("text", (sz * 0.6, sz * 2.9), self._subtitle(), (60, 60, 60), sz - 4, "l")]
        if self.build_mode:
            items.append(("text", (sz * 0.6, sz * 3.9), self.status_line(), PREVIEW, sz - 4, "l"))
        # rod labels, arrow values (loads, reactions, velocities) and node ids: the frames' placement
        # (render/labels.py: no two overlap, none on a marker or an arrow), in the frames' sizes
        from render.frame import rod_label_px
        from render.labels import place
        rod_px, id_px = rod_label_px(sz, fr.n_rods), sz - 3
        if len(fr.arrows) > 24:                                   # many: no values
            fr.arrows = [(t, h, rgb, "", a) for t, h, rgb, _, a in fr.arrows]
        font = live.get_font

        def measure(txt, kind):
            size = rod_px if kind == "rod" else sz if kind else id_px
            l, t, r, b = font(size).getbbox(txt)
            return r - l, b - t
        arrow_spots, node_spots, shown = place(fr, measure, sz)
        if self.view.labels:
            items += [("boxed", c, t, (10, 10, 10), rod_px, "c") for c, t in shown]
        for (tail, head, rgb, txt, _), c in zip(fr.arrows, arrow_spots):
            if c is not None and txt:
                items.append(("text", c, txt, rgb, sz, "c"))
        if fr.colourbar:
            items += live.colourbar_geometry(fr.colourbar[0], fr.colourbar[1], self.cw, self.H, sz,
                                             fr.colourbar[2] if len(fr.colourbar) > 2 else ())[4]
        for (_, txt, _, _), c in zip(fr.node_labels, node_spots):
            if c is not None:
                items.append(("text", c, txt, (70, 70, 70), id_px, "c"))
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
        for pid, u in mode.items():
            ux, uy = u[0], u[1]                  # a frame's mode has the rotation third (docs/frames.md)
            if pid in ids and math.hypot(ux, uy) > 0.05:
                c = P[ids.index(pid)]
                tails.append(c)
                heads.append(c + 45.0 * np.array([ux, -uy]))
        if tails:
            arrows = [(t, h, MECHANISM, "", True) for t, h in zip(tails, heads)]
            import render.window.canvas as live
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
