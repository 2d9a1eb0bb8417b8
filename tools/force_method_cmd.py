"""`fpm force-method`: the three stages of the adapted force method (docs/files.md), JSON and a
three-panel figure like the paper's Figure 7."""
import sys

import numpy as np


def add_parser(sub):
    r = sub.add_parser("force-method", help="the three stages of the adapted force method",
                       epilog="examples: fpm force-method scenes/hyperstatic_square.yaml --redundant rod:CD --png stages.png; "
                              "fpm force-method scenes/propped_cantilever.yaml --redundant support:A.rz --png stages.png; "
                              "fpm force-method scenes/continuous_beam.yaml --redundant hinge:BM2.start --png stages.png")
    r.add_argument("scene")
    r.add_argument("--redundant", required=True, help="rod:ID or support:NODE.x|y (|z in 3D); on a frame "
                                                       "support:NODE.x|y|rz (a reaction force or moment) or "
                                                       "hinge:BEAM.start|end (a beam's end moment, a hinge "
                                                       "inserted there)")
    r.add_argument("-o", "--output", help="JSON file (default: stdout)")
    r.add_argument("--png", help="three-panel figure of the stages")
    r.add_argument("--scale", type=float, help="displacement magnification in the figure")
    r.set_defaults(func=cmd_force_method)


def cmd_force_method(args):
    from tools.cli_helpers import InputError, load
    if args.png and not args.png.lower().endswith(".png"):
        raise InputError(f"--png: expected a .png file name, got '{args.png}'")
    scene = load(args.scene)
    from engine.lessons.force_method import ForceMethodError
    if getattr(scene, "beams", None) is not None:     # a frame (docs/frames.md)
        from engine.lessons.force_method_frame import force_method
    else:
        from engine.lessons.force_method import force_method
    from engine.model.model import build_model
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
    from tools.cli_helpers import write_json
    write_json(args.output, res.to_json())
    if args.png:
        three_panels(scene, model, res, args.png, args.scale)
    u = getattr(res, "units", ("m", "m/N", "N"))[2]
    print(f"fpm force-method: X = {res.X:.6g} {u} ({solver(model)} {res.X_exact:.6g} {u}, "
          f"error {res.relative_error:.2e}); superposition residual {res.superposition_residual:.2e}",
          file=sys.stderr)
    return 0


def solver(model):
    return "frame solve" if getattr(model, "beams", None) is not None else "direct stiffness"


def three_panels(scene, model, res, path, scale=None, panel=(560, 460)):
    """The paper's figure for §3.2: the original structure, the base structure under the load, and
    the base structure under the unit action × X, side by side at the scene's display scale, with
    node letters, the released redundant dashed, Δ0, Δ1, Δ2 with units and the check
    Δ0 = Δ1 + X·Δ2. Returns where the check line was drawn (for tests): {"text", "xy", "font_px"}."""
    from PIL import Image, ImageDraw
    from render.frame import Layout, build_frame, colour_scale_for, fit_camera
    from render.overlay import colourbar_image, draw_overlay, font
    from render.software import draw_geometry
    from render.animation import make_view
    st = res.stages
    kind, which, X, label = res.kind, res.which, res.X, res.label
    view = make_view(scene, model, scale, panel)
    view.node_ids = True if model.dim == 2 else None     # 3D: ids only on small structures (camera3d)
    unit = view.force_unit
    fmax = colour_scale_for(model)
    lay = Layout.of(panel[0], panel[1], colourbar=False, legend_lines=2)
    # the scene's display scale, lowered (and said so) where the base structure's larger
    # displacements would swamp the drawing (frame.collapse_scale's policy, at 0.4 × the size)
    from render.frame import collapse_scale
    sc = collapse_scale(model, view.scale, [s.x_drawn - model.x0 for s in st], limit=0.4)
    note = f" (reduced from × {view.scale:g}: the base structure moves far more)" if sc != view.scale else ""
    view.scale = sc
    drawn = [model.x0 + view.scale * (s.x_drawn - model.x0) for s in st]
    cam3d = None
    if model.dim == 3:                  # a space truss: the scene's 3D camera, rods in depth order
        from render.camera3d import Camera3D, fit
        cam3d = Camera3D.for_model(model, view.camera3d)
        cam = fit(model, view, cam3d, drawn)
        # room above the loaded joints for an arrow pushing down into them and its value
        # (the fit keeps 100 px around the structure; a vertical load's value above its
        # arrow's tail fell into the title band and was left out): a second fit
        _, up, _ = cam3d.basis()
        loaded = np.flatnonzero(np.any(np.abs(np.concatenate([s.loads for s in st], axis=1)) > 0, axis=1))
        lift = [d[loaded] + up * 2.0 * lay.text_px / cam.scale for d in drawn]
        cam = fit(model, view, cam3d, drawn + lift)
    else:
        cam = fit_camera(model, view, drawn, layout=lay)
    bar_w = 110
    out = Image.new("RGB", (panel[0] * 3 + bar_w, panel[1] + 96), (255, 255, 255))
    du, du2, xu = getattr(res, "units", ("m", "m/N", "N"))    # a frame's rz: rad, rad/(N m), N m
    dunit = (du, du, du2)              # Δ2: the response to a unit action, per newton (metre)
    what = (f"elongation of {label}" if kind == "rod" else f"rotation across the hinge at {label}"
            if kind == "hinge" else f"rotation of {label}" if du == "rad" else f"displacement of {label}")
    frame = getattr(model, "beams", None) is not None
    models = [s.frame_model(model) for s in st]
    if frame:                           # one depth of the moment diagram in all three panels
        from render.beams_draw import share_moment_scale
        share_moment_scale(models)
    base = f"hinge at {label}" if kind == "hinge" else f"{label} released"
    titles = ["(0) original structure", f"(1) base structure: {base}, the load",
              "(2) base structure: unit " + ("pair" if kind == "hinge" else "action") + " × X"]
    for k, s in enumerate(st):
        state, derived = s.frame_state()
        view.title = titles[k]
        if cam3d is not None:
            from render.camera3d import build_frame3d
            fr = build_frame3d(s.frame_model(model), state, derived, view, cam, cam3d, fmax, 0.0,
                               effects=("loads",), layout=lay)
        else:
            fr = build_frame(models[k], state, derived, view, cam, fmax, 0.0, effects=("loads",), layout=lay)
        fr.colourbar, fr.subtitle = None, ""
        per = "newton metre" if xu == "N m" else "newton"
        fr.legend = f"Δ{k} = {s.delta:.4g} {dunit[k]}  ({what}" + (f", per {per} of X)" if k == 2 else ")")
        im = draw_geometry(fr)
        if k > 0 and kind == "rod":             # the released rod, dashed
            i, j = model.rod_nodes[which]
            P = model.x0 + view.scale * (s.x_drawn - model.x0)
            P = cam.px(cam3d.project(P) if cam3d is not None else P)
            _dashed(ImageDraw.Draw(im), P[i], P[j], (120, 120, 120), 3)
        im = draw_overlay(im, fr)
        ImageDraw.Draw(im).line([(panel[0] - 1, 10), (panel[0] - 1, panel[1] - 10)], fill=(225, 225, 225))
        out.paste(im, (k * panel[0], 0))
    bar, _ = colourbar_image(fmax, unit, (0, 0, bar_w, panel[1] - 40), lay.text_px)
    out.paste(bar, (panel[0] * 3, 40), bar)
    d = ImageDraw.Draw(out)
    fpx = 17
    f = font(fpx)
    d0, d1, d2 = res.delta
    check = "Δ0 = Δ1 + X·Δ2"
    ku = "kN·m" if xu == "N m" else "kN"
    line1 = (f"{check}:  {d0:.4g} {du} = {d1:.4g} {du} + X × ({d2:.4g} {du2})   →   X = {X / 1e3:.5g} {ku}"
             f"   ({solver(model)} {res.X_exact / 1e3:.5g} {ku}, error {res.relative_error:.1e})")
    sup = "M0 = M1 + X·M2" if frame else "N0 = N1 + X·N2"
    brown = "brown: bending moments on the tension side;  " if frame else ""
    line2 = (f"superposition {sup}: residual {res.superposition_residual:.1e};  {brown}red = tension, "
             f"blue = compression;  displacements × {view.scale:g}{note};  redundant {label}")
    xy = (14, panel[1] + 14)
    d.text(xy, line1, fill=(20, 20, 20), font=f)
    d.text((14, panel[1] + 14 + int(fpx * 1.7)), line2, fill=(60, 60, 60), font=font(15))
    from render.writer import save_png
    save_png(out, path)
    return {"text": check, "xy": xy, "font_px": fpx}


def _dashed(d, p, q, rgb, width, dash=10, gap=7):
    L = float(np.hypot(*(q - p)))
    if L <= 0:
        return
    u = (q - p) / L
    t = 0.0
    while t < L:
        a, b = p + u * t, p + u * min(t + dash, L)
        d.line([tuple(a), tuple(b)], fill=rgb, width=width)
        t += dash + gap
