"""A whole headless animation's drawing: the view from the scene's hints (`make_view`), a camera
that fits every drawn frame (`camera_for`), and `FrameRenderer`, (model, state) → RGB image with
the chosen backend and the Pillow overlay. Used by `fpm render`, `fpm lesson`, `fpm bench`, the
window and the force-method pictures (it was in tools/render_cmd.py)."""


def make_view(scene, model, args_scale=None, size=(800, 500), labels=True):
    from render.frame import View
    v = scene.view
    unit = v.get("force_unit", "kN")
    scale = args_scale if args_scale is not None else float(v.get("scale", 1.0))
    cam = None
    if getattr(model, "dim", 2) == 3:
        from render.camera3d import DEFAULT
        cam = dict(v.get("camera") or DEFAULT)
    return View(scale=scale, force_unit=unit, labels=labels and bool(v.get("labels", True)),
                ghost=bool(v.get("ghost", True)), title=str(v.get("title", "")) or scene.name,
                width=size[0], height=size[1], camera3d=cam)


def camera_for(model, view, drawn=None, cam3d=None):
    """A fixed camera for the whole animation: the structure, the walls and, when given, every
    drawn configuration of the run (`drawn`, a first pass); otherwise the linear solution's
    envelope over the load history (× the display scale, ×1.5 for room); room for the arrows as
    far as their directions reach (frame.arrow_reach). No eigenvalue solve.
    A 3D model: the same, seen through `cam3d` (render/camera3d.py)."""
    from render.frame import arrow_reach, fit_camera
    from render.scale import linear_envelope
    extra = []
    if drawn is not None:
        extra = list(drawn)
    else:
        env = linear_envelope(model)
        if env is not None:
            extra = [model.x0 + 1.5 * view.scale * u for u in env["u"]]
    if cam3d is not None:
        from render import camera3d
        return camera3d.fit(model, view, cam3d, extra)
    return fit_camera(model, view, extra, reach=arrow_reach(model))


RASTER_MIN_RODS = 5000
VECTOR_MIN_RODS = 200     # software backend: above this the frame is drawn from arrays (render/software.py)
BUFFER_MAX_BYTES = 600e6    # first pass kept in memory up to this; above, the camera uses the envelope


class FrameRenderer:
    """(model, state) → RGB image, with the chosen backend and the Pillow overlay.

    A whole animation: `collect(state, derived, t)` for every frame while running, then
    `images()` — the camera then fits every frame, the colour scale knows every force (render/
    scale.py), and a collapse that would leave the frame, or a free body's contact with the structure, lowers
    the display scale (frame.display_scale)."""

    def __init__(self, model, view, effects, backend="auto"):
        from render.frame import colour_scale_for
        from render import ggui
        self.model, self.view, self.effects = model, view, effects
        self.cam3d = None
        if getattr(model, "dim", 2) == 3:
            from render.camera3d import Camera3D
            self.cam3d = Camera3D.for_model(model, view.camera3d)
            if backend == "auto":
                backend = "software"           # the 3D drawing: software path (no Vulkan)
            if backend not in ("software",):
                raise RuntimeError(f"a 3D scene draws with --backend software (not {backend})")
        self.t_end = None                       # the last frame's time (the orbit's end)
        self.camera = camera_for(model, view, cam3d=self.cam3d)
        self.fmax = colour_scale_for(model)
        self.frames = []
        if backend == "auto":      # measured in fpm bench: Pillow wins on small scenes, raster on large
            backend = "raster" if model.n_rods > RASTER_MIN_RODS else "software"
        if backend == "ggui" and not ggui.vulkan_available():
            raise RuntimeError("the ggui backend needs Vulkan (install libvulkan1 mesa-vulkan-drivers) "
                               "or use --backend software")
        self.backend = backend
        self.canvas = ggui.GguiCanvas(view.width, view.height) if backend == "ggui" else None
        self.raster = None
        if backend == "raster":
            from render.raster import Raster
            self.raster = Raster(view.width, view.height, max(model.n_rods, model.n_particles, 1))

    def can_buffer(self, n_frames):
        """Whether n_frames of this model fit the first-pass memory bound."""
        per = self._itemsize() * (6 * self.model.n_particles + 2 * self.model.n_rods)
        return n_frames * per <= BUFFER_MAX_BYTES

    def _itemsize(self):
        """Large models keep their frames in float32 (ample for drawing: a pixel is ~1e-3 of the frame)."""
        return 4 if self.model.n_rods + self.model.n_particles > 20000 else 8

    def collect(self, state, derived, t):
        """Keep one frame of the first pass (positions, velocities, plastic strains, forces)."""
        import numpy as np
        from engine.model.model import State
        if self._itemsize() == 4:    # float32 displacements (not positions: small motions survive)
            dt = np.float32
            st = State((state.x - self.model.x0).astype(dt), state.v.astype(dt), state.eps_p.astype(dt), t,
                       getattr(state, "rot", None))
        else:
            dt = np.float64
            st = State(state.x.copy(), state.v.copy(), state.eps_p.copy(), t, getattr(state, "rot", None))
        d = {"rod_force": np.asarray(derived["rod_force"]).astype(dt),
             "reaction": np.asarray(derived["reaction"]).astype(dt)}
        if "removed" in derived and np.any(derived["removed"]):   # rods an event removed
            d["removed"] = np.asarray(derived["removed"], bool).copy()
        d.update({k: np.array(derived[k]) for k in ("moment", "hinge", "reaction_moment") if k in derived})   # frames
        self.frames.append((st, d, t))

    def _frames(self):
        """The collected frames as (State with float64 positions, derived, t)."""
        import numpy as np
        from engine.model.model import State
        for st, d, t in self.frames:
            if st.x.dtype == np.float32:
                st = State(self.model.x0 + st.x, st.v.astype(float), st.eps_p.astype(float), t, st.rot)
                d = {k: (v if k == "removed" else np.asarray(v, float)) for k, v in d.items()}
            yield st, d, t

    def fit_to_frames(self):
        """Camera, display scale and colour scale from the collected frames."""
        import numpy as np
        from render.frame import colour_scale_for, display_scale, drawn_positions
        m = self.model
        if not self.frames:
            return
        U = np.array([st.x - m.x0 for st, _, _ in self._frames()])
        s, note = display_scale(m, self.view.scale, U)
        if s != self.view.scale:
            self.view.scale_note = note
            self.view.scale = s
        self.camera = camera_for(m, self.view, [drawn_positions(m, m.x0 + u, s) for u in U], cam3d=self.cam3d)
        self.t_end = self.frames[-1][2]
        discs = np.flatnonzero(m.radius > 0)
        if 0 < len(discs) <= 6 and not m.n_rods and "collisions" in self.effects:   # before and after, in words
            def speeds(st):
                return ", ".join(f"{m.particle_ids[i]} {np.hypot(*st.v[i]) if m.dim == 2 else np.linalg.norm(st.v[i]):.3g}"
                                 for i in discs)
            self.view.note = (f"speeds [m/s] before: {speeds(next(self._frames())[0])}; "
                              f"after: {speeds(list(self._frames())[-1][0])}")
        seen = max((float(np.abs(d["rod_force"]).max()) for _, d, _ in self._frames() if len(d["rod_force"])),
                   default=0.0)
        self.fmax = colour_scale_for(m, seen=seen)

    def images(self):
        """The collected frames, drawn with the fitted camera and scale."""
        self.fit_to_frames()
        for st, d, t in self._frames():
            yield self.image(st, d, t)

    def image(self, state, derived, t):
        from engine.model.model import buckled, yielded
        from render.frame import build_frame
        from render.overlay import draw_overlay
        from render.software import draw_geometry
        vector = self.raster is not None or (self.canvas is None and self.model.n_rods > VECTOR_MIN_RODS)
        kw = dict(effects=self.effects, yielded=yielded(self.model, derived["rod_force"]),
                  buckled=buckled(self.model, derived["rod_force"]), vector=vector)
        if self.cam3d is not None:
            from render.camera3d import build_frame3d
            frac = min(max(t / self.t_end, 0.0), 1.0) if self.t_end else 0.0
            fr = build_frame3d(self.model, state, derived, self.view, self.camera, self.cam3d,
                               self.fmax, t, frac, **kw)
        else:
            fr = build_frame(self.model, state, derived, self.view, self.camera, self.fmax, t, **kw)
        if vector and self.raster is None:      # NumPy rasteriser: no per-rod Python call
            from render.software import draw_arrays
            im = draw_arrays(fr)
            fr.ghost, fr.rods, fr.discs, fr.nodes = [], [], [], []
            im = draw_geometry(fr, im)           # supports on top (few)
        elif self.raster is not None:
            im = self.raster.draw(fr)
            from render.software import draw_geometry as _draw
            fr.ghost, fr.rods, fr.discs, fr.nodes = [], [], [], []
            im = _draw(fr, im)          # supports on top (few)
        elif self.canvas is not None:
            self.canvas.draw(fr)
            im = self.canvas.capture()
        else:
            im = draw_geometry(fr)
        self.last_frame = fr
        return draw_overlay(im, fr)
