"""`fpm render`: a headless lecture animation (GIF, a self-contained web page and/or numbered PNGs),
no GPU or display needed."""
import math
import os
import sys


def add_parser(sub):
    r = sub.add_parser("render", help="headless animation: GIF, web page and/or numbered PNG frames",
                       epilog="example: fpm render scenes/hyperstatic_square.yaml -o square.gif --frames-dir frames/; "
                              "fpm render scenes/pratt_bridge.yaml -o pratt.html (one self-contained page)")
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="GIF file (.gif) or web page (.html) to write")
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


def cmd_render(args):
    from tools.cli_helpers import InputError, load, parse_size, progress_printer
    if not args.output and not args.frames_dir:
        raise InputError("give -o anim.gif (or page.html) and/or --frames-dir DIR")
    page = bool(args.output) and args.output.lower().endswith((".html", ".htm"))
    if args.output and not page and not args.output.lower().endswith(".gif"):
        raise InputError(f"-o: expected a .gif or .html file name, got '{args.output}'")
    if args.fps is not None and not 1 <= args.fps <= 100:
        raise InputError(f"--fps: expected 1..100, got {args.fps}")
    if args.frames is not None and not 2 <= args.frames <= 2000:
        raise InputError(f"--frames: expected 2..2000, got {args.frames}")
    if args.scale is not None and not args.scale > 0:
        raise InputError(f"--scale: must be positive, got {args.scale}")
    scene = load(args.scene)
    size = parse_size(args.size) if args.size else parse_size(str(scene.view.get("size", "800x500")))
    from engine.model.model import build_model
    from engine.run.runner import make_simulation, run, settings_for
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
    from engine.model.limits import check_frames_pixels

    def too_many(place, msg):
        raise InputError(f"{'--frames' if args.frames else place}: {msg}")
    check_frames_pixels(too_many, "view.frames", min(n_frames, total + 1), size)
    from tools.backend import init
    init(args.arch)
    from render.animation import FrameRenderer, make_view
    from render.writer import GifWriter, PngWriter
    view = make_view(scene, model, args.scale, size, labels=not args.no_labels)
    view.node_ids = {"auto": None, "on": True, "off": False}[args.node_ids]
    view.description = scene.description or ""
    view.fps = fps
    scale0 = view.scale
    renderer = FrameRenderer(model, view, st.effects, args.backend)
    recorder = None
    if page:
        from render.page import PageRecorder
        recorder = PageRecorder(model, n_frames)
    writers = []
    try:
        if args.output and not page:
            writers.append(GifWriter(args.output, fps))
        if args.frames_dir:
            writers.append(PngWriter(args.frames_dir))
            if writers[-1].stale:
                print(f"fpm render: removed {writers[-1].stale} frames of an earlier run from "
                      f"{args.frames_dir}", file=sys.stderr)
        sim = make_simulation(model, st)

        buffered = renderer.can_buffer(n_frames) and bool(writers)

        def on_frame(s):
            s.refresh()
            if recorder is not None:
                recorder.add(s.get_state(), s.derived(), s.t)
            if not writers:
                return
            if buffered:
                renderer.collect(s.get_state(), s.derived(), s.t)
            else:          # too large to keep: draw at once with the envelope camera
                im = renderer.image(s.get_state(), s.derived(), s.t)
                for w in writers:
                    w.add(im)

        out = run(sim, st, frame_every=every, on_frame=on_frame,
                  progress=progress_printer(f"fpm render {os.path.basename(args.scene)}"))
        last = None
        # static mode relaxes in pseudo-time (t stays at the loads' final time): its picture is the
        # equilibrium it reached, not the unloaded start that the first frame holds
        static = st.mode == "static" and out.status != "diverged"
        if static:
            renderer.frames.clear()
            if recorder is not None:
                recorder.frames.clear()
        if recorder is not None and out.status != "diverged" and (not recorder.frames or out.time > recorder.frames[-1][0]):
            recorder.add(out.state, out.derived, out.time, last=True)
        if buffered:      # the first pass is in memory: camera and scale fit every frame
            if (static or renderer.frames and out.time > renderer.frames[-1][2]) and out.status != "diverged":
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
        if recorder is not None:
            _write_page(args.output, model, view, scale0, renderer, recorder)
    except BaseException:           # an error or Ctrl-C: no partial frame set, no temp file left
        for w in writers:
            w.abort()
        raise
    if page:
        n, what = len(recorder.frames), "web page"
    else:
        n, what = (len(writers[0].frames) if args.output else writers[0].count), f"{renderer.backend} backend"
    print(f"fpm render: {n} frames ({what}), t = 0 … {out.time:.3g} s"
          + (f" → {args.output}" if args.output else "") + (f" and {args.frames_dir}/" if args.frames_dir else ""),
          file=sys.stderr)
    if out.status == "diverged":
        print(f"fpm: diverged: {out.message}", file=sys.stderr)
        return 3
    return 0


def _write_page(path, model, view, scale0, renderer, recorder):
    """The web page of the recorded frames: the same display scale and colour scale as the frames
    (the scene's scale before the frames' fit, then the one rule of render/frame.py)."""
    import copy
    import numpy as np
    from render.frame import colour_scale_for
    from render.page import write_page
    v = copy.copy(view)
    v.scale = scale0
    seen = max((float(np.abs(f).max()) for _, _, f, _, _ in recorder.frames if len(f)), default=0.0)
    write_page(path, model, v, recorder, colour_scale_for(model, seen=seen),
               cam3d=view.camera3d if getattr(model, "dim", 2) == 3 else None)
