"""The imgui control panel of `fpm view` (a mixin of `render.window.app2d.ViewerApp`): run control,
speed and dt, display toggles, effects, the structure check and diagnosis, the selection's
properties (numbers with units) and the force method."""
import math
from functools import lru_cache

import numpy as np

from render.window.draw2d import PANEL


def _moved(slider, value):
    """imgui sliders hand back float32: only a change beyond float32 resolution is an edit."""
    return abs(slider - value) > 1e-6 * max(1.0, abs(value))



PANEL_CHAR_PX = 7.0      # imgui's default font: ~7 px a character


@lru_cache(maxsize=256)
def wrap_lines(text, width):
    """Panel lines of at most `width` characters (cached: the panel is redrawn every frame)."""
    import textwrap
    return tuple(textwrap.wrap(text, width)) or ("",)


class ControlPanel:
    # -- panel --------------------------------------------------------------------------------
    def wrap_chars(self):
        """Characters per panel line: the panel's width over imgui's ~7 px glyphs, less padding
        (a line never runs past the panel's edge, nor under its scroll bar)."""
        return max(20, int((PANEL[2] * self.W - 40) / PANEL_CHAR_PX))

    def _wrapped(self, gui, text, width=None, color=None):
        for line in wrap_lines(text, width or self.wrap_chars()):
            gui.text(line, color=color) if color else gui.text(line)

    def panel(self, gui):
        """The panel for this frame (the loop runs it guarded: a refused edit from a slider or a
        check box is shown as a key's is; the imgui window is closed either way)."""
        gui.begin("Controls", *PANEL)
        try:
            self._panel_lines(gui)
        finally:
            gui.end()

    def _panel_lines(self, gui):
        s, mon = self.s, self.mon
        gui.text(f"{self.name}")
        self._wrapped(gui, f"t = {s.sim.t:.4f} s   " + (mon.real_time_text() if s.running else "paused (space)"),
                      color=(1.0, 0.8, 0.3) if mon.ratio < 0.95 and s.running else None)
        if mon.note:                                   # a verdict the live run went on from
            self._wrapped(gui, mon.note)
        for label, key in (("Run / pause", " "), ("Step", "s"), ("Reset", "r"), ("Undo (z)", "z"), ("Redo (y)", "y")):
            if gui.button(label):                       # the keys' actions, guarded as a key press is
                self.on_key(key)
        sp = gui.slider_float("speed x", mon.speed, 0.01, 1.0)
        if _moved(sp, mon.speed):
            mon.speed = float(sp)
            s.log.append(("speed", {"speed": mon.speed}))
        fr = gui.slider_float("dt / stable dt", s.run.dt_fraction, 0.05, 1.2)
        if _moved(fr, s.run.dt_fraction):
            s.set_dt_fraction(fr)
        for line in mon.accuracy_text():
            self._wrapped(gui, line)
        self.view.scale = gui.slider_float("disp. scale x", self.view.scale, 1.0, 500.0)
        self.view.labels = gui.checkbox("labels (kN)", self.view.labels)
        self.node_ids = gui.checkbox("node ids (i)", self.node_ids)
        b = gui.checkbox("build mode (b)", self.build_mode)
        if b != self.build_mode:
            self.on_key("b")
        if self.build_mode and self.dim == 2:          # frames are planar: the choice is 2D's
            beam = gui.checkbox("next member: beam (t), else rod", self.member == "beam")
            if beam != (self.member == "beam"):
                self.on_key("t")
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
        self._wrapped(gui, "red tension, blue compression, grey ~0;", color=(0.95, 0.55, 0.55))
        self._wrapped(gui, "orange halo yielding (thin: has yielded), Fy on the bar: yield forces; green loads;",
                      color=(1.0, 0.65, 0.2))
        self._wrapped(gui, "purple reactions, cyan selected, magenta diagnosis", color=(0.3, 0.85, 0.95))
        self.show_keys = gui.checkbox("keys", self.show_keys)
        if self.show_keys:                              # made from the key table of the mode
            for line in self.key_help():
                self._wrapped(gui, line, color=(0.8, 0.8, 0.8))

    def key_help(self):
        """The on-screen key help: one line per row of the mode's key table (render/window/keys.py)."""
        from render.window.keys import help_lines
        return help_lines(self.key_table())

    def selection_panel(self, gui):
        s = self.s
        kind, k = s.selection
        m = s.model
        unit = self.view.force_unit
        if kind == "rod" and k < m.n_rods:
            d = s.sim.derived()
            ends = f"{m.particle_ids[m.rod_nodes[k, 0]]}-{m.particle_ids[m.rod_nodes[k, 1]]}"
            gui.text(f"rod {m.rod_ids[k]} ({ends}): N = {d['rod_force'][k] / 1e3:+.2f} kN")
            if m.beams is not None and m.beams.is_beam[k] and "moment" in d:
                Ma, Mb = d["moment"][k]
                ei = float(m.beams.EI[k])
                self._wrapped(gui, f"beam: EI = {_eng(ei)}N m2   M = {Ma / 1e3:+.2f}, {Mb / 1e3:+.2f} kN m")
                lg = gui.slider_float("EI (log scale)", math.log10(ei), 0.0, 10.0)
                if _moved(lg, math.log10(ei)):
                    s.set_rod(k, "EI", 10 ** lg)
            ea = float(m.EA[k])
            lg = gui.slider_float("EA (log scale)", math.log10(ea), 2.0, 12.0)
            gui.text(f"EA = {_eng(ea)}N")
            if _moved(lg, math.log10(ea)):
                s.set_rod(k, "EA", 10 ** lg)
            for key, label in (("yield_tension", "yield tension kN"), ("yield_compression", "yield compr. kN")):
                cur = getattr(m, key)[k]
                cur_kn = cur / 1e3 if np.isfinite(cur) else 0.0
                new = gui.slider_float(label, cur_kn, 0.0, max(1000.0, 2 * cur_kn))
                if _moved(new, cur_kn):             # 0 on the slider: no limit (inf, as in a scene without the key)
                    s.set_rod(k, key, new * 1e3 if new > 0 else np.inf)
            c = gui.slider_float("damping N s/m", float(m.damping[k]), 0.0, max(1e5, 2 * float(m.damping[k])))
            if _moved(c, m.damping[k]):
                s.set_rod(k, "damping", c)
            if gui.button("Force method: this rod"):
                self.run_force_method(f"rod:{m.rod_ids[k]}")
            from render.window.predict import predict_panel
            predict_panel(gui, self, k)
        elif kind == "particle" and k < m.n_particles:
            R = s.sim.derived()["reaction"][k]
            gui.text(f"particle {m.particle_ids[k]}")
            if m.support[k].any():
                comps = ", ".join(f"{r / 1e3:+.2f}" for r in R)
                gui.text(f"R = ({comps}) kN   |R| = {math.hypot(*R) / 1e3:.2f} kN")
            mass = gui.slider_float("own mass kg", float(m.own_mass[k]), 0.0, max(100.0, 2 * float(m.own_mass[k])))
            if _moved(mass, m.own_mass[k]):
                s.set_particle(k, "mass", mass)
            rad = gui.slider_float("radius m", float(m.radius[k]), 0.0, max(1.0, 2 * float(m.radius[k])))
            if _moved(rad, m.radius[k]):
                s.set_particle(k, "radius", rad)
            for c in "xyz"[:m.dim]:
                key = f"support_{c}"
                on = bool(m.support[k, "xyz".index(c)])
                new = gui.checkbox(f"support {c}", on)
                if new != on:
                    s.set_particle(k, key, new)
            if m.beams is not None and m.dim == 2:     # a frame's joint: its rotation held (a clamp)
                on = bool(m.beams.rz[k])
                new = gui.checkbox("support rz (clamp)", on)
                if new != on:
                    s.set_particle(k, "support_rz", new)
            loads = np.flatnonzero(m.load_node == k)
            if len(loads) and m.dim == 3:        # the particle's first load: its magnitude, same direction
                q = int(loads[0])
                f = s.base_load_force[q]
                mag = float(np.linalg.norm(f)) / 1e3
                new_mag = gui.slider_float("load kN", mag, 0.0, max(500.0, 2 * mag))
                if _moved(new_mag, mag) and mag > 0:
                    s.set_load_force(q, f * (new_mag / mag))
            elif len(loads):                    # the particle's first load: magnitude and direction
                q = int(loads[0])
                fx, fy = s.base_load_force[q]
                mag, ang = math.hypot(fx, fy) / 1e3, math.degrees(math.atan2(fy, fx))
                new_mag = gui.slider_float("load kN", mag, 0.0, max(500.0, 2 * mag))
                new_ang = gui.slider_float("load angle deg", ang, -180.0, 180.0)
                if _moved(new_mag, mag) or _moved(new_ang, ang):
                    s.set_load(q, new_mag * 1e3, new_ang)
            if gui.button("Add load 10 kN down"):
                s.add_load(k, -1e4 * np.eye(m.dim)[-1])      # down: -y in 2D, -z in 3D
        if self.fm:
            for line in self.fm:
                self._wrapped(gui, line)
        if self.fm_result is not None and m.dim == 2:      # the stage pictures are 2D drawings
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
        from engine.lessons.force_method import ForceMethodError, force_method
        try:
            res = force_method(self.s.model, redundant)
            self.fm_result, self.fm_stage, self.stage_image = res, 0, None
            d = res.delta
            self.fm = [f"force method, redundant {redundant}:",
                       f"  D0 = {d[0]:.4g} m   D1 = {d[1]:.4g} m",
                       f"  D2 = {d[2]:.4g} m/N",
                       f"  X = {res.X / 1e3:.2f} kN (exact {res.X_exact / 1e3:.2f} kN)"]
            self.s.log.append(("force_method", {"redundant": redundant, "X": res.X, "X_exact": res.X_exact}))
        except ForceMethodError as e:
            import textwrap
            self.fm = textwrap.wrap(str(e), 52)


def _eng(v):
    """1.6464e8 → '164.6 M' (engineering prefixes for a panel readout)."""
    for p, f in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(v) >= f:
            return f"{v / f:.4g} {p}"
    return f"{v:.4g} "
