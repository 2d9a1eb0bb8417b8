"""`fpm lesson`: the yield sequence of a slowly loaded structure, the dynamic run beside the
exact event-to-event elastic–plastic solution: a load–displacement plot and a JSON summary.
`fpm lesson SCENE --remove ROD [--at T]`: sudden member loss instead (tools/member_loss_cmd.py)."""
import os
import sys

import numpy as np


def add_parser(sub):
    r = sub.add_parser("lesson", help="yield sequence: dynamic run vs the exact event-to-event solution; "
                       "with --remove: sudden member loss",
                       epilog="examples: fpm lesson scenes/hyperstatic_lesson.yaml -o out/lesson\n"
                              "          fpm lesson scenes/pratt_member_loss.yaml --remove U2L3 -o out/loss")
    r.add_argument("scene")
    r.add_argument("-o", "--output", default="out/lesson", help="output folder")
    r.add_argument("--remove", metavar="ROD", help="sudden member loss: the rod removed at --at; writes "
                   "member_loss.json and member_loss.png")
    r.add_argument("--at", type=float, metavar="T", help="time of the loss [s] (default: the scene's "
                   "event for that rod, else half the duration)")
    from tools.cli_helpers import add_max_steps
    add_max_steps(r)
    r.set_defaults(func=cmd_lesson)


def cmd_lesson(args):
    from tools.cli_helpers import InputError, load
    if args.remove is not None:
        from tools.member_loss_cmd import cmd_member_loss
        return cmd_member_loss(args)
    if args.at is not None:
        raise InputError("--at: goes with --remove ROD (the time of the member loss)")
    scene = load(args.scene)
    node_probes = [p for p in scene.probes if p["kind"] == "node" and p["quantity"] == "displacement"]
    if not node_probes or not scene.loads:
        raise InputError(f"{os.path.basename(args.scene)}: the lesson needs loads and a "
                         "history probe {node: X, quantity: displacement}")
    from tools.backend import init
    init("cpu")
    from engine.analysis.collapse import event_to_event
    from engine.model.model import build_model
    from engine.run.runner import make_simulation, run, settings_for
    model = build_model(scene)
    st = settings_for(scene, model, max_steps=args.max_steps)
    renderer = figure_renderer(scene, model, st)
    every = max(1, (max(1, int(st.duration / st.dt)) // 120))

    def on_frame(sim):                   # a first pass for the mechanism figure's camera
        sim.refresh()
        renderer.collect(sim.get_state(), sim.derived(), sim.t)

    out = run(make_simulation(model, st), st, probes=scene.probes, history_every=scene.history_every,
              frame_every=every, on_frame=on_frame)
    e2e = event_to_event(model)
    probe = node_probes[0]
    # history columns: time, then two per node probe (x, y) and one per rod probe
    col = 1 + sum(2 if p["kind"] == "node" else 1 for p in scene.probes[:scene.probes.index(probe)])
    F = model.load_force
    k_main = int(np.argmax(np.hypot(*F.T)))
    direction = F[k_main] / np.hypot(*F[k_main])
    hist = np.array(out.history)
    P = np.array([np.hypot(*F[k_main]) * model.load_factor(t)[k_main] for t in hist[:, 0]])
    u = hist[:, col:col + 2] @ direction
    i = probe["index"]
    ue = [e["u"][i] @ direction for e in e2e["events"]]
    Pe = [e["lambda"] * np.hypot(*F[k_main]) for e in e2e["events"]]
    os.makedirs(args.output, exist_ok=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.plot(np.array(u) * 1e3, P / 1e3, label="FPM (dynamic, slow ramp)", lw=2)
    ax.plot(np.array(ue) * 1e3, np.array(Pe) / 1e3, "k--o", label="exact event-to-event (small displacements)")
    if np.isfinite(e2e["collapse_lambda"]):
        ax.axhline(e2e["collapse_lambda"] * np.hypot(*F[k_main]) / 1e3, color="grey", lw=0.8)
    buckles = dict(zip(model.rod_ids, model.buckling_governs))   # on the Euler load, not yield
    for e, p_, uu in zip(e2e["events"][1:], Pe[1:], ue[1:]):
        ax.annotate(_event_label(e["yielded"], buckles), (uu * 1e3, p_ / 1e3), textcoords="offset points",
                    xytext=(8, -14))
    ax.set_xlabel(f"displacement of {probe['id']} along the load [mm]")
    ax.set_ylabel("load [kN]")
    ax.set_xlim(0, max(ue[-1] * 1e3 * 2.5, 1e-3))
    ax.set_title(f"{scene.name}: load–displacement")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    png = os.path.join(args.output, "load_displacement.png")
    from render.writer import save_png
    save_png(fig, png, dpi=100)
    plt.close(fig)
    mech = os.path.join(args.output, "mechanism.png")
    mechanism_figure(renderer, out, mech)
    summary = {"scene": scene.name, "status": out.status, "message": out.message,
               "exact": {"order": e2e["order"], "loads_N": Pe[1:],
                         "buckled": [r for r, b in buckles.items() if b and any(r in o for o in e2e["order"])],
                         "collapse_N":
                         e2e["collapse_lambda"] * float(np.hypot(*F[k_main])) if np.isfinite(e2e["collapse_lambda"]) else None}}
    from tools.cli_helpers import write_json
    write_json(os.path.join(args.output, "lesson.json"), summary)
    print("fpm lesson: " + yield_order_text(e2e["order"], Pe[1:]) + f"; dynamic run: {out.status}"
          + (f" ({out.message})" if out.status == "collapsed" else "") + f" → {png}, {mech}", file=sys.stderr)
    return 0


def yield_order_text(order, loads):
    """'exact yield order: CD at 239.8 kN, then AC + BD at 367.0 kN' (the rods of one event
    joined); 'no rod yields in the exact solution' for none."""
    if not len(order):
        return "no rod yields in the exact solution"
    events = [" + ".join(map(str, ev)) + (f" at {p / 1e3:.1f} kN" if p is not None else "")
              for ev, p in zip(order, list(loads) + [None] * (len(order) - len(loads)))]
    return "exact yield order: " + ", then ".join(events)


def figure_renderer(scene, model, st, size=(800, 500)):
    """The renderer of the lesson's mechanism figure: the scene's view, the one colour scale."""
    from render.animation import FrameRenderer, make_view
    return FrameRenderer(model, make_view(scene, model, None, size), st.effects, "software")


def mechanism_figure(renderer, out, path):
    """The last state of the run (the mechanism, or the final yielded state), with the camera and
    display scale fitted over the whole run, so the collapse stays in the frame."""
    renderer.collect(out.state, out.derived, out.time)
    renderer.fit_to_frames()
    renderer.view.title = f"{renderer.view.title or renderer.model.name}: {out.status} at t = {out.time:.3g} s"
    from render.writer import save_png
    save_png(renderer.image(out.state, out.derived, out.time), path)


def _event_label(rods, buckles):
    """"CD yield", "AC + BD yield", "AC buckles", "AC buckles, BD yield"."""
    bk = [r for r in rods if buckles.get(r)]
    yl = [r for r in rods if not buckles.get(r)]
    parts = ([" + ".join(bk) + (" buckle" if len(bk) > 1 else " buckles")] if bk else []) + \
        ([" + ".join(yl) + " yield"] if yl else [])
    return ", ".join(parts)
