"""`fpm view`: the interactive window. Without a usable display or Vulkan it exits 1 with one
line saying what is missing (never the GLFW abort: the display is checked first, FACTS.md)."""
import ctypes
import ctypes.util
import os
import sys


def add_parser(sub):
    r = sub.add_parser("view", help="the interactive GGUI window (build, drag, edit, load)",
                       epilog="example: fpm view scenes/hyperstatic_square.yaml   (fpm view: an empty canvas)")
    r.add_argument("scene", nargs="?", help="scene file (none: an empty canvas to build on)")
    r.add_argument("--size", default="1280x720", help="window size WIDTHxHEIGHT")
    r.add_argument("--log", help="append the applied commands as JSON lines to this file")
    r.add_argument("--exit-after", type=float, help="close after this many seconds (demos, tests)")
    r.add_argument("--run", action="store_true", help="start the simulation running as the window opens")
    r.add_argument("--screenshot", help="save the last frame (window and panel) to this PNG when closing (Esc or --exit-after)")
    r.set_defaults(func=cmd_view)


def display_problem():
    """None when a window can open, else what is missing (one line)."""
    disp = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if not disp:
        return "no display (DISPLAY is not set)"
    if os.environ.get("DISPLAY"):
        name = ctypes.util.find_library("X11")
        if not name:
            return "no X11 client library (libX11) to open the display"
        x11 = ctypes.cdll.LoadLibrary(name)
        x11.XOpenDisplay.restype = ctypes.c_void_p
        x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        d = x11.XOpenDisplay(None)
        if not d:
            return f"cannot open the display {os.environ['DISPLAY']!r}"
        x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
        x11.XCloseDisplay(d)
    from render.ggui import vulkan_available
    if not vulkan_available():
        return "no Vulkan (install libvulkan1 mesa-vulkan-drivers)"
    return None


def cmd_view(args):
    from tools.cli_helpers import load, parse_size
    size = parse_size(args.size)
    scene = load(args.scene) if args.scene else None
    problem = display_problem()
    if problem:
        print(f"fpm view: {problem}; the window needs a display and Vulkan. For headless "
              f"animations use: fpm render SCENE -o anim.gif", file=sys.stderr)
        return 1
    from tools.backend import init
    init("cpu")
    from engine.session.commands import Session
    from engine.model.model import build_model
    from engine.model.scene import parse_scene
    from render.window import ViewerApp, ViewerApp3D
    from render.animation import make_view
    if scene is None:
        scene = parse_scene({"format": "fpm-scene/1", "name": "New structure"}, "new.yaml")
    model = build_model(scene)
    from engine.analysis.check import run_warnings
    for w in run_warnings(model):
        print(f"fpm: warning: {w}", file=sys.stderr)
    if args.scene:     # fpm run's settings: the same verdict (engine/run/watch.py); what it refuses, too
        session = Session.for_scene(scene, model)
    else:              # an empty canvas: an open-ended live run
        session = Session(model, integrator=scene.integrator, precision=scene.precision)
    session.running = bool(args.run)
    view = make_view(scene, model, None, (int(size[0] * 0.68), size[1]))
    window = ViewerApp3D if model.dim == 3 else ViewerApp      # 3D: a GGUI scene, an orbit camera
    app = window(session, view, scene.name, size=size, log_path=args.log,
                 out_dir=os.path.dirname(os.path.abspath(args.screenshot)) if args.screenshot else ".")
    app.run(exit_after=args.exit_after, screenshot=args.screenshot)
    if args.exit_after is not None:
        print(app.summary)                 # docs/user-guide.md: the fps line, for measuring from outside
        print(app.detail, file=sys.stderr)
    print(f"fpm view: {app.mon.closing_line()}")     # the verdict, as fpm run states it
    return 0
