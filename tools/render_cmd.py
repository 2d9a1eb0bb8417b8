"""`fpm render`: a headless lecture animation (GIF and/or numbered PNGs), no GPU or display needed."""
import math
import os
import sys


def add_parser(sub):
    r = sub.add_parser("render", help="headless animation: GIF and/or numbered PNG frames",
                       epilog="example: fpm render scenes/hyperstatic_square.yaml -o square.gif --frames-dir frames/")
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="GIF file to write")
    r.add_argument("--frames-dir", help="also write numbered PNG frames into this folder")
    r.add_argument("--fps", type=_whole, help="frames per second of the GIF (default 20)")
    r.add_argument("--size", help="WIDTHxHEIGHT in pixels (default 800x500)")
    r.add_argument("--scale", type=float, help="displacement magnification (default: the scene's view.scale)")
    r.add_argument("--duration", type=float, help="simulated seconds (default: the scene's)")
    r.add_argument("--frames", type=_whole, default=None, help="number of frames (default: fps × duration, at most 150)")
    r.add_argument("--backend", default="auto", choices=("auto", "ggui", "software", "raster"),
                   help="software: Pillow; raster: a Taichi raster kernel (large scenes); ggui: Vulkan "
                        "offscreen canvas; auto: software up to 5,000 rods, raster above")
    r.add_argument("--no-labels", action="store_true", help="leave the rod force labels out")
    r.add_argument("--node-ids", choices=("auto", "on", "off"), default="auto",
                   help="draw the particle ids (auto: when the scene names its nodes and has at most 40)")
    r.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "vulkan", "gpu"))
    from tools.cli_helpers import add_max_steps
    add_max_steps(r)
    r.set_defaults(func=cmd_render)


def _whole(text):
    from tools.cli_helpers import whole_number
    return whole_number(text)


def make_view(scene, model, args_scale=None, size=(800, 500), labels=True):
    from render.frame import View
    v = scene.view
    unit = v.get("force_unit", "kN")
    scale = args_scale if args_scale is not None else float(v.get("scale", 1.0))
    return View(scale=scale, force_unit=unit, labels=labels and bool(v.get("labels", True)),
                ghost=bool(v.get("ghost", True)), title=str(v.get("title", "")) or scene.name,
                width=size[0], height=size[1])


def camera_for(model, view, drawn=None):
    """A fixed camera for the whole animation: the structure, the walls and, when given, every
    drawn configuration of the run (`drawn`, a first pass); otherwise the linear solution's
    envelope over the load history (× the display scale, ×1.5 for room). No eigenvalue solve."""
    from render.frame import fit_camera
    from render.scale import linear_envelope
    extra = []
    if drawn is not None:
        extra = list(drawn)
    else:
        env = linear_envelope(model)
        if env is not None:
            extra = [model.x0 + 1.5 * view.scale * u for u in env["u"]]
    return fit_camera(model, view, extra)


RASTER_MIN_RODS = 5000
VECTOR_MIN_RODS = 200     # software backend: above this the frame is drawn from arrays (render/software.py)
BUFFER_MAX_BYTES = 600e6    # first pass kept in memory up to this; above, the camera uses the envelope


class FrameRenderer:
    """(model, state) → RGB image, with the chosen backend and the Pillow overlay.

    A whole animation: `collect(state, derived, t)` for every frame while running, then
    `images()` — the camera then fits every frame, the colour scale knows every force (render/
    scale.py), and a collapse that would leave the frame lowers the display scale (frame.collapse_scale)."""

    def __init__(self, model, view, effects, backend="auto"):
        from render.frame import colour_scale_for
        from render import ggui
        self.model, self.view, self.effects = model, view, effects
        self.camera = camera_for(model, view)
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
        from engine.model import State
        if self._itemsize() == 4:    # float32 displacements (not positions: small motions survive)
            dt = np.float32
            st = State((state.x - self.model.x0).astype(dt), state.v.astype(dt), state.eps_p.astype(dt), t)
        else:
            dt = np.float64
            st = State(state.x.copy(), state.v.copy(), state.eps_p.copy(), t)
        d = {"rod_force": np.asarray(derived["rod_force"]).astype(dt),
             "reaction": np.asarray(derived["reaction"]).astype(dt)}
        self.frames.append((st, d, t))

    def _frames(self):
        """The collected frames as (State with float64 positions, derived, t)."""
        import numpy as np
        from engine.model import State
        for st, d, t in self.frames:
            if st.x.dtype == np.float32:
                st = State(self.model.x0 + st.x, st.v.astype(float), st.eps_p.astype(float), t)
                d = {k: np.asarray(v, float) for k, v in d.items()}
            yield st, d, t

    def fit_to_frames(self):
        """Camera, display scale and colour scale from the collected frames."""
        import numpy as np
        from render.frame import collapse_scale, colour_scale_for
        m = self.model
        if not self.frames:
            return
        U = np.array([st.x - m.x0 for st, _, _ in self._frames()])
        s = collapse_scale(m, self.view.scale, U)
        if s != self.view.scale:
            self.view.scale_note = f"reduced from × {self.view.scale:g} to keep the motion in the frame"
            self.view.scale = s
        self.camera = camera_for(m, self.view, [m.x0 + s * u for u in U])
        discs = np.flatnonzero(m.radius > 0)
        if 0 < len(discs) <= 6 and not m.n_rods and "collisions" in self.effects:   # before and after, in words
            def speeds(st):
                return ", ".join(f"{m.particle_ids[i]} {np.hypot(*st.v[i]):.3g}" for i in discs)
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
        from engine.result import buckled, yielded
        from render.frame import build_frame
        from render.overlay import draw_overlay
        from render.software import draw_geometry
        vector = self.raster is not None or (self.canvas is None and self.model.n_rods > VECTOR_MIN_RODS)
        fr = build_frame(self.model, state, derived, self.view, self.camera, self.fmax, t,
                         effects=self.effects, yielded=yielded(self.model, derived["rod_force"]),
                         buckled=buckled(self.model, derived["rod_force"]), vector=vector)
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


def cmd_render(args):
    from tools.cli_helpers import InputError, load, parse_size, progress_printer
    if not args.output and not args.frames_dir:
        raise InputError("give -o anim.gif and/or --frames-dir DIR")
    if args.output and not args.output.lower().endswith(".gif"):
        raise InputError(f"-o: expected a .gif file name, got '{args.output}'")
    if args.fps is not None and not 1 <= args.fps <= 100:
        raise InputError(f"--fps: expected 1..100, got {args.fps}")
    if args.frames is not None and not 2 <= args.frames <= 2000:
        raise InputError(f"--frames: expected 2..2000, got {args.frames}")
    if args.scale is not None and not args.scale > 0:
        raise InputError(f"--scale: must be positive, got {args.scale}")
    scene = load(args.scene)
    size = parse_size(args.size) if args.size else parse_size(str(scene.view.get("size", "800x500")))
    from engine.model import build_model
    from engine.runner import make_simulation, run, settings_for
    model = build_model(scene)
    st = settings_for(scene, model, duration=args.duration, max_steps=args.max_steps)
    # an animation shows the whole duration, except that a scene with `stop: equilibrium` stops
    # once at rest (then holds its last frame for half a second) unless --frames/--duration say otherwise
    stop_at_rest = st.stop_equilibrium and args.frames is None and args.duration is None \
        and "frames" not in scene.view
    st.stop_equilibrium = stop_at_rest
    for w in st.warnings:
        print(f"fpm: warning: {w}", file=sys.stderr)
    fps = args.fps or int(scene.view.get("fps", 20))
    total = max(1, math.ceil(st.duration / st.dt * (1 - 1e-12)))
    n_frames = args.frames or int(scene.view.get("frames", min(150, max(2, round(st.duration * fps) + 1))))
    if not args.frames and "frames" not in scene.view and "collisions" in st.effects:
        # a collision lasts an instant: at least 60 frames over the run (slow motion), so the
        # approach, the impact and the rebound each span several frames
        n_frames = max(n_frames, 60)
    every = max(1, math.ceil(total / (n_frames - 1)))
    if not args.frames and "frames" not in scene.view and "collisions" in st.effects:
        every = max(1, total // (n_frames - 1))      # at least n_frames, as far as the steps allow
    from engine.limits import check_frames_pixels

    def too_many(place, msg):
        raise InputError(f"{'--frames' if args.frames else place}: {msg}")
    check_frames_pixels(too_many, "view.frames", min(n_frames, total + 1), size)
    from tools.backend import init
    init(args.arch)
    from render.writer import GifWriter, PngWriter
    view = make_view(scene, model, args.scale, size, labels=not args.no_labels)
    view.node_ids = {"auto": None, "on": True, "off": False}[args.node_ids]
    renderer = FrameRenderer(model, view, st.effects, args.backend)
    writers = []
    try:
        if args.output:
            writers.append(GifWriter(args.output, fps))
        if args.frames_dir:
            writers.append(PngWriter(args.frames_dir))
            if writers[-1].stale:
                print(f"fpm render: removed {writers[-1].stale} frames of an earlier run from "
                      f"{args.frames_dir}", file=sys.stderr)
        sim = make_simulation(model, st)

        buffered = renderer.can_buffer(n_frames)

        def on_frame(s):
            s.refresh()
            if buffered:
                renderer.collect(s.get_state(), s.derived(), s.t)
            else:          # too large to keep: draw at once with the envelope camera
                im = renderer.image(s.get_state(), s.derived(), s.t)
                for w in writers:
                    w.add(im)

        out = run(sim, st, frame_every=every, on_frame=on_frame,
                  progress=progress_printer(f"fpm render {os.path.basename(args.scene)}"))
        last = None
        if buffered:      # the first pass is in memory: camera and scale fit every frame
            if renderer.frames and out.time > renderer.frames[-1][2] and out.status != "diverged":
                renderer.collect(out.state, out.derived, out.time)       # the state it stopped in
            for im in renderer.images():
                for w in writers:
                    w.add(im)
                last = im
        if stop_at_rest and out.status == "equilibrium" and last is not None:
            for _ in range(max(1, fps // 2)):
                for w in writers:
                    w.add(last)
        for w in writers:
            w.close()
    except BaseException:           # an error or Ctrl-C: no partial frame set, no temp file left
        for w in writers:
            w.abort()
        raise
    n = len(writers[0].frames) if args.output else writers[0].count
    print(f"fpm render: {n} frames ({renderer.backend} backend), t = 0 … {out.time:.3g} s"
          + (f" → {args.output}" if args.output else "") + (f" and {args.frames_dir}/" if args.frames_dir else ""),
          file=sys.stderr)
    if out.status == "diverged":
        print(f"fpm: diverged: {out.message}", file=sys.stderr)
        return 3
    return 0
