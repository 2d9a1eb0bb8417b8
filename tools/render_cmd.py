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
    r.add_argument("--fps", type=int, help="frames per second of the GIF (default 20)")
    r.add_argument("--size", help="WIDTHxHEIGHT in pixels (default 800x500)")
    r.add_argument("--scale", type=float, help="displacement magnification (default: the scene's view.scale)")
    r.add_argument("--duration", type=float, help="simulated seconds (default: the scene's)")
    r.add_argument("--frames", type=int, default=None, help="number of frames (default: fps × duration, at most 150)")
    r.add_argument("--backend", default="auto", choices=("auto", "ggui", "software", "raster"),
                   help="software: Pillow; raster: a Taichi raster kernel (large scenes); ggui: Vulkan "
                        "offscreen canvas; auto: software up to 5,000 rods, raster above")
    r.add_argument("--no-labels", action="store_true", help="leave the rod force labels out")
    r.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "vulkan", "gpu"))
    r.set_defaults(func=cmd_render)


def make_view(scene, model, args_scale=None, size=(800, 500), labels=True):
    from render.frame import View
    v = scene.view
    unit = v.get("force_unit", "kN")
    scale = args_scale if args_scale is not None else float(v.get("scale", 1.0))
    return View(scale=scale, force_unit=unit, labels=labels and bool(v.get("labels", True)),
                ghost=bool(v.get("ghost", True)), title=str(v.get("title", "")) or scene.name,
                width=size[0], height=size[1])


def camera_for(model, view):
    """A fixed camera for the whole animation: the structure, its linear deformed shape at full
    load (× the display scale, with room to spare), and the walls."""
    from engine import statics
    from render.frame import Camera, view_bounds
    extra = []
    lin = None
    try:
        # the dense direct-stiffness solve is for lecture-size models only
        if model.n_rods and model.n_particles <= statics.DENSE_MAX:
            lin = statics.solve(model)
            extra.append(model.x0 + 1.5 * view.scale * lin["u"])
    except statics.Mechanism:
        lin = None
    lo, hi = view_bounds(model, extra)
    return Camera.fit(lo, hi, view.width, view.height), lin


RASTER_MIN_RODS = 5000


class FrameRenderer:
    """(model, state) → RGB image, with the chosen backend and the Pillow overlay."""

    def __init__(self, model, view, effects, backend="auto"):
        from render.frame import colour_scale
        from render import ggui
        self.model, self.view, self.effects = model, view, effects
        self.camera, lin = camera_for(model, view)
        self.fmax = colour_scale(model, lin["N"] if lin is not None else None)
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
            view.labels = False     # 5,000+ labels would be unreadable

    def image(self, state, derived, t):
        from engine.result import buckled, yielded
        from render.frame import build_frame
        from render.overlay import draw_overlay
        from render.software import draw_geometry
        fr = build_frame(self.model, state, derived, self.view, self.camera, self.fmax, t,
                         effects=self.effects, yielded=yielded(self.model, derived["rod_force"]),
                         buckled=buckled(self.model, derived["rod_force"]),
                         vector=self.raster is not None)
        if self.raster is not None:
            im = self.raster.draw(fr)
            from render.software import draw_geometry as _draw
            fr.ghost, fr.rods, fr.discs, fr.nodes = [], [], [], []
            im = _draw(fr, im)          # supports on top (few)
        elif self.canvas is not None:
            self.canvas.draw(fr)
            im = self.canvas.capture()
        else:
            im = draw_geometry(fr)
        return draw_overlay(im, fr)


def cmd_render(args):
    from tools.cli import InputError, load, parse_size, progress_printer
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
    size = parse_size(args.size) if args.size else tuple(int(v) for v in str(scene.view.get("size", "800x500")).split("x"))
    from engine.model import build_model
    from engine.runner import make_simulation, run, settings_for
    model = build_model(scene)
    st = settings_for(scene, model, duration=args.duration)
    st.stop_equilibrium = False      # an animation shows the whole duration
    for w in st.warnings:
        print(f"fpm: warning: {w}", file=sys.stderr)
    fps = args.fps or int(scene.view.get("fps", 20))
    total = max(1, math.ceil(st.duration / st.dt * (1 - 1e-12)))
    n_frames = args.frames or int(scene.view.get("frames", min(150, max(2, round(st.duration * fps) + 1))))
    every = max(1, math.ceil(total / (n_frames - 1)))
    from tools.backend import init
    init(args.arch)
    from render.writer import GifWriter, PngWriter
    view = make_view(scene, model, args.scale, size, labels=not args.no_labels)
    renderer = FrameRenderer(model, view, st.effects, args.backend)
    writers = []
    if args.output:
        writers.append(GifWriter(args.output, fps))
    if args.frames_dir:
        writers.append(PngWriter(args.frames_dir))
    sim = make_simulation(model, st)

    def on_frame(s):
        s.refresh()
        im = renderer.image(s.get_state(), s.derived(), s.t)
        for w in writers:
            w.add(im)

    out = run(sim, st, frame_every=every, on_frame=on_frame,
              progress=progress_printer(f"fpm render {os.path.basename(args.scene)}"))
    for w in writers:
        w.close()
    n = len(writers[0].frames) if args.output else writers[0].count
    print(f"fpm render: {n} frames ({renderer.backend} backend), t = 0 … {out.time:.3g} s"
          + (f" → {args.output}" if args.output else "") + (f" and {args.frames_dir}/" if args.frames_dir else ""),
          file=sys.stderr)
    if out.status == "diverged":
        print(f"fpm: diverged: {out.message}", file=sys.stderr)
        return 3
    return 0
