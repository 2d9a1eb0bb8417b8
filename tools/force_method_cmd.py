"""`fpm force-method`: the three stages of the adapted force method (SPEC §5), JSON and a
three-panel figure like the paper's Figure 7."""
import json
import sys

import numpy as np


def add_parser(sub):
    r = sub.add_parser("force-method", help="the three stages of the adapted force method",
                       epilog="example: fpm force-method scenes/hyperstatic_square.yaml --redundant rod:CD --png stages.png")
    r.add_argument("scene")
    r.add_argument("--redundant", required=True, help="rod:ID or support:NODE.x|y")
    r.add_argument("-o", "--output", help="JSON file (default: stdout)")
    r.add_argument("--png", help="three-panel figure of the stages")
    r.add_argument("--scale", type=float, help="displacement magnification in the figure")
    r.set_defaults(func=cmd_force_method)


def cmd_force_method(args):
    from tools.cli import InputError, load
    if args.png and not args.png.lower().endswith(".png"):
        raise InputError(f"--png: expected a .png file name, got '{args.png}'")
    scene = load(args.scene)
    from engine.force_method import ForceMethodError, force_method, public
    from engine.model import build_model
    model = build_model(scene)
    if model.has_yield or model.n_loads and (np.any(model.load_ramp > 0) or np.any(model.load_sched_start >= 0)):
        print("fpm: warning: superposition holds only in the linear range; the stages run elastic, "
              "with loads at their full value", file=sys.stderr)
    from tools.backend import init
    init("cpu")
    try:
        res = force_method(model, args.redundant)
    except ForceMethodError as e:
        raise InputError(str(e))
    from engine.result import write_atomic
    text = json.dumps(public(res), indent=1, allow_nan=False)
    if args.output:
        write_atomic(args.output, text + "\n")
    else:
        sys.stdout.write(text + "\n")
    if args.png:
        three_panels(scene, model, res, args.png, args.scale)
    print(f"fpm force-method: X = {res['X']:.6g} N (direct stiffness {res['X_exact']:.6g} N, "
          f"error {res['relative_error']:.2e}); superposition residual {res['superposition_residual']:.2e}",
          file=sys.stderr)
    return 0


def three_panels(scene, model, res, path, scale=None, panel=(520, 420)):
    from PIL import Image, ImageDraw
    from engine.force_method import _stage_model, _unit_action, _loads
    from engine.model import State
    from render.frame import Camera, build_frame, view_bounds
    from render.overlay import draw_overlay, font
    from render.software import draw_geometry
    from tools.render_cmd import make_view
    s0, s1, s2 = res["_stages"]
    kind, which, X = res["_kind"], res["_which"], res["X"]
    base_rods, base_sup = res["_base_rods"], res["_base_support"]
    view = make_view(scene, model, scale, panel)
    all_rods = np.arange(model.n_rods)
    u_max = max(np.abs(s["x"] - model.x0).max() for s in (s0, s1))
    if scale is None:
        span = float(np.ptp(model.x0, axis=0).max())
        view.scale = float(10 ** np.floor(np.log10(0.08 * span / max(u_max, 1e-300))))
    fmax = float(np.abs(s0["N"]).max())
    label = model.rod_ids[which] if kind == "rod" else f"{model.particle_ids[which[0]]}.{'xy'[which[1]]}"
    panels = [("(0) original structure", all_rods, model.support, _loads(model), s0, 1.0),
              ("(1) base structure, load", base_rods, base_sup, _loads(model), s1, 1.0),
              (f"(2) base structure, X = {X / 1e3:.4g} kN", base_rods, base_sup,
               _unit_action(model, kind, which) * X, s2, X)]
    extra = [model.x0 + view.scale * (s["x"] - model.x0) * f for *_, s, f in panels]
    lo, hi = view_bounds(model, extra)
    cam = Camera.fit(lo, hi, panel[0], panel[1], margins=(40, 70, 40, 50))
    out = Image.new("RGB", (panel[0] * 3, panel[1] + 40), (255, 255, 255))
    for k, (title, rods, sup, F, s, f) in enumerate(panels):
        sm = _stage_model(model, rods, sup, F)
        x = model.x0 + (s["x"] - model.x0) * f
        derived = {"rod_force": s["N"][rods] * f, "reaction": s["R"] * f}
        view.title = title
        fr = build_frame(sm, State(x, np.zeros_like(x), np.zeros(len(rods)), 0.0), derived, view, cam,
                         fmax, 0.0, effects=("loads",))
        fr.colourbar, fr.subtitle, fr.legend = None, "", ""
        im = draw_overlay(draw_geometry(fr), fr)
        out.paste(im, (k * panel[0], 0))
    d = ImageDraw.Draw(out)
    f = font(15)
    d.text((12, panel[1] + 8), f"Adapted force method, redundant {label}: D0 = D1 + X D2 gives X = {X / 1e3:.5g} kN "
           f"(direct stiffness {res['X_exact'] / 1e3:.5g} kN); N0 = N1 + X N2, residual "
           f"{res['superposition_residual']:.1e}; red = tension, blue = compression; displacements x {view.scale:g}",
           fill=(30, 30, 30), font=f)
    from engine.result import atomic_path
    with atomic_path(path) as tmp:
        out.save(tmp, format="PNG")
