"""Pictures that read right for any valid scene: one colour scale everywhere, labels that never
overlap, a camera that holds every frame, the Δ glyph in the force-method figure."""
import glob
import os

import numpy as np
import pytest
from PIL import Image

from engine.analysis import statics
from engine.model.effects import infer_effects
from engine.model.model import build_model
from engine.model.scene import load_scene
from render.frame import NEUTRAL, colour_scale_for
from tests.conftest import SCENES, load
from render.animation import FrameRenderer, make_view


def warren_schedule(folder):
    """A Warren bridge whose deck loads start at zero, pass one after another and vanish."""
    n, L, h = 6, 3.0, 2.5
    ps = [f"  - {{id: B{i}, pos: [{i * L}, 0.0]{', support: [x, y]' if i == 0 else ', support: [y]' if i == n else ''}}}"
          for i in range(n + 1)] + [f"  - {{id: T{i}, pos: [{i * L + L / 2}, {h}]}}" for i in range(n)]
    rods = []
    for i in range(n):
        rods += [f"  - {{id: B{i}B{i + 1}, nodes: [B{i}, B{i + 1}], material: steel}}",
                 f"  - {{id: B{i}T{i}, nodes: [B{i}, T{i}], material: steel}}",
                 f"  - {{id: T{i}B{i + 1}, nodes: [T{i}, B{i + 1}], material: steel}}"]
        if i < n - 1:
            rods.append(f"  - {{id: T{i}T{i + 1}, nodes: [T{i}, T{i + 1}], material: steel}}")
    loads = [f"  - {{node: B{i}, force: [0, -40.0e3], schedule: [[0, 0], [{0.5 * i}, 0], [{0.5 * i + 1}, 1], [{0.5 * i + 2}, 0]]}}"
             for i in range(1, n)]
    path = os.path.join(folder, "warren.yaml")
    with open(path, "w") as fh:
        fh.write("format: fpm-scene/1\nname: Warren bridge, loads passing\n"
                 "simulation: {dt: auto, integrator: verlet, duration: 6.0}\n"
                 "materials:\n  steel: {EA: 1.0e9, damping: 5.0e4, mass_per_length: 60.0}\n"
                 "particles:\n" + "\n".join(ps) + "\nrods:\n" + "\n".join(rods) +
                 "\nloads:\n" + "\n".join(loads) + "\nview: {scale: 100, force_unit: kN}\n")
    return path


def test_schedule_from_zero_keeps_a_sane_scale(tmp_path):
    scene = load_scene(warren_schedule(tmp_path))
    model = build_model(scene)
    # the independent solver at every schedule corner: the peak |N| over the load history
    times = sorted(set(model.sched_t.tolist()))
    peak = max(np.abs(statics.solve(model, F=model.external_force(t))["N"]).max() for t in times)
    assert peak > 1e4                                  # 40 kN loads: tens of kN in the chords
    fmax, src = colour_scale_for(model, explain=True)
    assert src == "linear" and fmax == pytest.approx(peak, rel=1e-6)
    # at t = 0 every rod carries nothing: its pixels are grey, not saturated red or blue
    view = make_view(scene, model, size=(800, 500), labels=False)
    r = FrameRenderer(model, view, infer_effects(model), "software")
    assert r.fmax == pytest.approx(peak, rel=1e-6)
    zero = {"rod_force": np.zeros(model.n_rods), "reaction": np.zeros((model.n_particles, 2))}
    im = r.image(model.state(), zero, 0.0)
    for k in range(model.n_rods):
        i, j = model.rod_nodes[k]
        p = r.camera.px(0.5 * (model.x0[i] + model.x0[j]))
        got = np.array(im.getpixel((int(round(p[0])), int(round(p[1])))))
        assert np.abs(got - np.array(NEUTRAL)).max() <= 12, (model.rod_ids[k], got)


@pytest.mark.parametrize("name", ["hyperstatic_lesson.yaml", "pratt_bridge.yaml"])
def test_render_window_lesson_force_method_share_one_scale(name):
    from engine.session.commands import Session
    from engine.run.runner import settings_for
    from render.window import ViewerApp
    from tools.lesson_cmd import figure_renderer
    scene = load(name)
    model = build_model(scene)
    st = settings_for(scene, model)
    render = FrameRenderer(model, make_view(scene, model, size=(800, 500)), st.effects, "software").fmax
    window = ViewerApp(Session(model), make_view(scene, model, None, (600, 500)), scene.name, size=(880, 500)).fmax
    lesson = figure_renderer(scene, model, st).fmax
    assert render == window == lesson == colour_scale_for(model)
    if model.has_yield:
        assert render == pytest.approx(2.15e5)        # the yield force, not the elastic 403 kN


def _label_check(fr):
    """Independent of render/labels.py: no two boxes intersect; no box covers a node marker or
    an arrow (its shaft sampled every 2 px)."""
    B = np.array([b[:4] for b in fr.boxes], float).reshape(-1, 4)
    for k in range(len(B)):
        o = B[k + 1:]
        hit = (B[k, 0] < o[:, 2]) & (o[:, 0] < B[k, 2]) & (B[k, 1] < o[:, 3]) & (o[:, 1] < B[k, 3])
        assert not hit.any(), (fr.boxes[k], [fr.boxes[k + 1 + j] for j in np.flatnonzero(hit)])
    for c, r in list(fr.nodes) + [(c, r) for c, r, _ in fr.discs]:
        hit = (B[:, 0] < c[0] + r) & (c[0] - r < B[:, 2]) & (B[:, 1] < c[1] + r) & (c[1] - r < B[:, 3])
        assert not hit.any(), ("node", c, B[hit])
    for tail, head, *_ in fr.arrows:
        L = float(np.hypot(*(head - tail)))
        for t in np.linspace(0, 1, max(2, int(L / 2))):
            p = tail + t * (head - tail)
            inside = (B[:, 0] < p[0]) & (p[0] < B[:, 2]) & (B[:, 1] < p[1]) & (p[1] < B[:, 3])
            assert not inside.any(), ("arrow", p, B[inside])
    x0, y0, x1, y1 = fr.layout.drawing
    assert (B[:, 0] >= x0).all() and (B[:, 2] <= x1).all() and (B[:, 1] >= y0).all() and (B[:, 3] <= y1).all()


SHIPPED = sorted(os.path.basename(p) for p in glob.glob(os.path.join(SCENES, "*.yaml")))


@pytest.mark.parametrize("name", SHIPPED)
def test_no_two_labels_overlap_on_the_shipped_scenes(name):
    scene = load(name)
    model = build_model(scene)
    try:
        if not model.n_rods or model.n_particles > 300:
            raise ValueError("no linear solution drawn")
        lin = statics.solve(model)
        x, N, R = model.x0 + lin["u"], lin["N"], lin["reaction"]
    except (statics.Mechanism, ValueError):
        x, N, R = model.x0, np.zeros(model.n_rods), np.zeros((model.n_particles, 2))
    view = make_view(scene, model, size=(800, 500))
    r = FrameRenderer(model, view, infer_effects(model), "software")
    st = model.state()
    st.x = x
    derived = {"rod_force": N, "reaction": R}
    if model.beams is not None:         # a frame: its own linear solution, moments drawn
        from engine.analysis import frame_statics
        lin = frame_statics.solve(model)
        st.x, st.rot["theta"] = model.x0 + lin["u"][:, :2], lin["u"][:, 2]
        derived = {"rod_force": lin["N"], "reaction": lin["reaction"][:, :2], "moment": lin["moment"],
                   "hinge": np.zeros((model.n_rods, 2), bool)}
    r.image(st, derived, 100.0)
    fr = r.last_frame
    if model.n_rods and view.labels:
        assert fr.labels, "no rod label shown"
    _label_check(fr)


def test_no_two_labels_overlap_on_a_dense_random_truss(tmp_path):
    rng = np.random.default_rng(3)
    n = 160
    pts = rng.uniform([0, 0], [12, 7], (n, 2))
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    pairs = {tuple(sorted((i, int(j)))) for i in range(n) for j in np.argsort(d[i])[:4]}
    lines = ["format: fpm-scene/1", "name: random truss", "materials:", "  m: {EA: 1.0e7, mass_per_length: 1.0}",
             "particles:"]
    lines += [f"  - {{id: N{i}, pos: [{p[0]:.4f}, {p[1]:.4f}]{', support: [x, y]' if p[1] < 0.8 else ''}}}"
              for i, p in enumerate(pts)]
    lines += ["rods:"] + [f"  - {{id: R{k}, nodes: [N{i}, N{j}], material: m}}" for k, (i, j) in enumerate(sorted(pairs))]
    lines += ["loads:"] + [f"  - {{node: N{i}, force: [{rng.normal() * 1e3:.1f}, {-abs(rng.normal()) * 1e3:.1f}]}}"
                           for i in rng.choice(n, 12, replace=False)]
    path = tmp_path / "rand.yaml"
    path.write_text("\n".join(lines) + "\n")
    scene = load_scene(str(path))
    model = build_model(scene)
    for size in ((800, 500), (1280, 720)):
        view = make_view(scene, model, size=size)
        view.node_ids = True
        r = FrameRenderer(model, view, infer_effects(model), "software")
        st = model.state()
        F = rng.normal(0, 1e3, model.n_rods)
        R = np.where(model.support, rng.normal(0, 1e3, (model.n_particles, 2)), 0.0)
        r.image(st, {"rod_force": F, "reaction": R}, 0.0)
        fr = r.last_frame
        assert len(fr.boxes) > 20
        _label_check(fr)


def test_camera_holds_every_node_of_every_frame_and_states_its_policy(tmp_path):
    """A rod pendulum swinging through a large angle, drawn at the scene's × 50: the display
    scale is lowered (and said so) and every frame's every node lies in the drawing."""
    from engine.run.runner import make_simulation, run, settings_for
    path = tmp_path / "pendulum.yaml"
    path.write_text("""format: fpm-scene/1
name: pendulum
simulation: {dt: auto, duration: 1.2}
gravity: [0, -9.81]
materials:
  m: {EA: 1.0e6, mass_per_length: 0.1}
particles:
  - {id: A, pos: [0, 0], support: [x, y]}
  - {id: B, pos: [1.0, 0], mass: 1.0}
rods:
  - {id: AB, nodes: [A, B], material: m}
view: {scale: 50}
""")
    scene = load_scene(str(path))
    model = build_model(scene)
    st = settings_for(scene, model)
    r = FrameRenderer(model, make_view(scene, model, size=(640, 400)), st.effects, "software")
    sim = make_simulation(model, st)

    def on_frame(s):
        s.refresh()
        r.collect(s.get_state(), s.derived(), s.t)

    run(sim, st, frame_every=200, on_frame=on_frame)
    images = list(r.images())
    assert len(images) >= 5
    assert r.view.scale < 50 and "reduced" in r.view.scale_note
    x0, y0, x1, y1 = r.last_frame.layout.drawing
    for state, _, _ in r.frames:
        P = r.camera.px(model.x0 + r.view.scale * (state.x - model.x0))
        assert (P[:, 0] >= x0).all() and (P[:, 0] <= x1).all() and (P[:, 1] >= y0).all() and (P[:, 1] <= y1).all()
    swing = max(np.abs(s.x[1, 1]) for s, _, _ in r.frames)
    assert swing > 0.5                                 # it really swung far


def test_force_method_png_has_the_delta_glyph(tmp_path):
    from PIL import ImageDraw
    from render.overlay import font
    from tools.force_method_cmd import three_panels
    path = tmp_path / "three_bar.yaml"      # one redundant, three rods: the stages settle fast
    path.write_text("""format: fpm-scene/1
name: three-bar
materials:
  s: {EA: 1.0e7, damping: 2.0e3, mass_per_length: 1.0}
particles:
  - {id: A, pos: [0, 0], support: [x, y]}
  - {id: B, pos: [1, 0], support: [x, y]}
  - {id: C, pos: [2, 0], support: [x, y]}
  - {id: D, pos: [1, -1]}
rods:
  - {id: AD, nodes: [A, D], material: s}
  - {id: BD, nodes: [B, D], material: s}
  - {id: CD, nodes: [C, D], material: s}
loads:
  - {node: D, force: [2.0e3, -5.0e3]}
view: {scale: 100}
""")
    scene = load_scene(str(path))
    model = build_model(scene)
    res = _linear_force_method(model, "BD")
    png = tmp_path / "fm.png"
    where = three_panels(scene, model, res, str(png))
    im = Image.open(png).convert("L")
    f = font(where["font_px"])
    # the font really has Δ: its bitmap is not the missing-glyph box
    assert np.asarray(f.getmask("Δ")).tolist() != np.asarray(f.getmask("\u0378")).tolist()
    # the figure holds exactly the pixels of "Δ0" drawn alone with that font at that place
    ref = Image.new("L", im.size, 255)
    ImageDraw.Draw(ref).text(where["xy"], "Δ0", fill=20, font=f)
    box = ImageDraw.Draw(ref).textbbox(where["xy"], "Δ", font=f)
    a = np.asarray(im.crop(box), float)
    b = np.asarray(ref.crop(box), float)
    assert b.std() > 20 and np.abs(a - b).max() <= 2
    box_glyph = Image.new("L", im.size, 255)
    ImageDraw.Draw(box_glyph).text(where["xy"], "\u0378", fill=20, font=f)
    assert np.abs(a - np.asarray(box_glyph.crop(box), float)).max() > 60


def _linear_force_method(model, rod):
    """The force method's result, its stages from the direct-stiffness solver (the figure test
    needs the numbers, not the dynamic relaxation that `engine.lessons.force_method` runs)."""
    from engine.lessons.force_method import assemble, unit_action
    w = model.rod_ids.index(rod)
    base = np.array([r for r in range(model.n_rods) if r != w])
    F = model.nodal_loads()
    sol = [statics.solve(model, F=F), statics.solve(model, F=F, rods=base),
           statics.solve(model, F=unit_action(model, "rod", w), rods=base)]
    runs = [{"x": model.x0 + s["u"], "x_small": model.x0 + s["u"], "scale": 1.0, "N": s["N"], "R": s["reaction"]}
            for s in sol]
    return assemble(model, f"rod:{rod}", runs, float(sol[0]["N"][w]), sol[0]["N"])


def test_collision_frames_follow_the_event_with_velocities(tmp_path):
    from tools import cli
    from tests.conftest import scene_path
    frames = tmp_path / "f"
    assert cli.main(["render", scene_path("collision_iii.yaml"), "--frames-dir", str(frames), "--size", "400x250"]) == 0
    import math
    from engine.run.runner import settings_for
    scene = load("collision_iii.yaml")
    model = build_model(scene)
    st = settings_for(scene, model)
    steps = math.ceil(st.duration / st.dt * (1 - 1e-12))
    # 0.2 s in slow motion: 60 frames, or every step where the run has fewer (it had 5 frames)
    assert len(os.listdir(frames)) >= min(60, steps + 1) and len(os.listdir(frames)) > 40
    r = FrameRenderer(model, make_view(scene, model, size=(400, 250)), ("collisions",), "software")
    st = model.state()
    r.image(st, {"rod_force": np.zeros(0), "reaction": np.zeros((2, 2))}, 0.0)
    arrows = [a for a in r.last_frame.arrows if a[3].endswith("m/s")]
    assert len(arrows) == 1 and arrows[0][3] == "5 m/s"   # P1 at 5 m/s, P2 at rest: no arrow


def test_linear_envelope_matches_the_direct_stiffness_solver(tmp_path):
    """The envelope behind the colour scale and the camera: conjugate gradients above 60
    particles, a Cholesky below; both against engine/analysis/statics.py (dense, eigenvalue-checked)."""
    from render import scale
    from tools.bench import lattice_model
    _, model, _ = lattice_model(10, 8, str(tmp_path))          # 99 particles: the CG path
    assert model.n_particles > scale.DENSE_MAX_PARTICLES
    env = scale.linear_envelope(model)
    ref = statics.solve(model)
    assert np.abs(env["N"][-1] - ref["N"]).max() <= 1e-6 * np.abs(ref["N"]).max()
    assert np.abs(env["u"][-1] - ref["u"]).max() <= 1e-6 * np.abs(ref["u"]).max()
    # a mechanism has no linear solution: the colour scale falls back to what is seen
    loose = model.with_changes(support=np.zeros_like(model.support))
    assert scale.linear_envelope(loose) is None
    assert colour_scale_for(loose.with_changes(yield_tension=np.full(model.n_rods, np.inf),
                                               yield_compression=np.full(model.n_rods, np.inf)),
                            seen=5.0e4, explain=True) == (5.0e4, "seen")


def test_walls_are_drawn_where_the_particles_bounce(tmp_path):
    # the camera made room for the walls box but the frame did not draw it: discs bounced off nothing
    from render.frame import WALL
    p = tmp_path / "walls.yaml"
    p.write_text("format: fpm-scene/1\nname: Walls\nsimulation: {dt: auto, duration: 0.1}\n"
                 "particles:\n  - {id: a, pos: [0, 0], vel: [1, 0], mass: 1, radius: 0.1}\n"
                 "  - {id: b, pos: [0.5, 0], mass: 1, radius: 0.1}\n"
                 "walls: {box: [-1, -1, 2, 1], ground: -0.5, restitution: 1.0}\n")
    scene = load_scene(str(p))
    model = build_model(scene)
    r = FrameRenderer(model, make_view(scene, model, size=(400, 250)), ("collisions", "walls"), "software")
    im = r.image(model.state(), {"rod_force": np.zeros(0), "reaction": np.zeros((2, 2))}, 0.0)
    cam = r.camera
    for world in ([0.5, -1.0], [0.5, 1.0], [-1.0, 0.0], [2.0, 0.0], [1.5, -0.5]):   # box edges, ground
        x, y = np.round(cam.px(np.array(world, float))).astype(int)
        assert im.getpixel((int(x), int(y)))[:3] == WALL, world


BALLS_ON_A_TRUSS = """format: fpm-scene/1
name: Balls on a truss
simulation: {dt: auto, duration: 0.6}
gravity: [0, -9.81]
materials:
  steel: {EA: 1.0e7, damping: 1.0e3, mass_per_length: 5.0}
particles:
  - {id: A, pos: [0.0, 0.0], support: [x, y], radius: 0.05}
  - {id: B, pos: [2.0, 0.0], support: [y], radius: 0.05}
  - {id: C, pos: [1.0, 1.0], radius: 0.1}
%s
rods:
  - {id: AB, nodes: [A, B], material: steel}
  - {id: AC, nodes: [A, C], material: steel}
  - {id: BC, nodes: [B, C], material: steel}
collisions: {restitution: 0.7}
walls: {box: [-2, -1, 3, 3], restitution: 0.8}
view: {force_unit: kN}
"""
BALLS = """  - {id: ball1, pos: [1.0, 1.6], vel: [0, -3], mass: 5, radius: 0.15}
  - {id: ball2, pos: [-1.0, 1.2], vel: [6, 0], mass: 2, radius: 0.1}
  - {id: ball3, pos: [0.2, 1.2], mass: 2, radius: 0.1}"""


def test_free_balls_leave_the_colour_scale_to_the_structure_and_the_run(tmp_path, monkeypatch):
    """Free balls made the linear solve a mechanism: the scale was the largest force in the
    sampled frames. Now the model's part is the linear solution of the supported, rod-connected
    part (the structure alone, from the independent solver); the balls' impacts, which reach far
    more (kN against 49 N of self-weight), raise it to the run's largest force in the frames."""
    scene = tmp_path / "balls.yaml"
    scene.write_text(BALLS_ON_A_TRUSS % BALLS)
    (tmp_path / "truss.yaml").write_text(BALLS_ON_A_TRUSS % "")
    model = build_model(load_scene(str(scene)))
    truss = build_model(load_scene(str(tmp_path / "truss.yaml")))       # the structure alone
    want = float(np.abs(statics.solve(truss)["N"]).max())
    assert colour_scale_for(model, explain=True) == (pytest.approx(want, rel=1e-9), "linear")
    assert colour_scale_for(model, seen=0.5 * want, explain=True) == (pytest.approx(want, rel=1e-9), "linear")
    assert colour_scale_for(model, seen=4.28e3, explain=True) == (4.28e3, "run")
    from render import animation
    from tools import cli
    got = []
    fit = animation.FrameRenderer.fit_to_frames

    def spy(self):
        fit(self)
        seen = max(float(np.abs(d["rod_force"]).max()) for _, d, _ in self._frames())
        got.append((self.fmax, seen))
    monkeypatch.setattr(animation.FrameRenderer, "fit_to_frames", spy)
    assert cli.main(["render", str(scene), "-o", str(tmp_path / "b3.gif"), "--frames", "3"]) == 0
    (fmax, seen), = got
    assert fmax == pytest.approx(max(want, seen), rel=1e-12)


def test_a_moving_load_sets_the_colour_scale_without_frames():
    """The vehicle crossing the Pratt bridge: the envelope saw the load only at its start (on
    the support) and after it left, so the scale came from the sampled frames. Now: the largest
    |N| of the direct-stiffness solutions with 100 kN at each deck particle (and self-weight)."""
    model = build_model(load("pratt_crossing.yaml"))
    g = model.mass[:, None] * model.gravity[None, :]
    want = 0.0
    for node in ("L0", "L1", "L2", "L3", "L4"):
        F = g.copy()
        F[model.particle_ids.index(node)] += model.move_force[0]
        want = max(want, float(np.abs(statics.solve(model, F=F)["N"]).max()))
    assert want > 1e5      # the top chord at mid-span: 100 kN · 16 m / 4 / 4 m plus self-weight
    assert colour_scale_for(model, seen=3.0e3, explain=True) == (pytest.approx(want, rel=1e-9), "linear")


MIXED = """format: fpm-scene/1
name: weak brace beside an elastic leg
simulation: {{duration: 1.0}}
particles:
  - {{id: A, pos: [0.0, 0.0], support: [x, y]}}
  - {{id: B, pos: [4.0, 0.0], support: [x, y]}}
  - {{id: C, pos: [1.0, 3.0], mass: 10}}
rods:
  - {{id: AC, nodes: [A, C], EA: 2.0e8{weak}}}
  - {{id: BC, nodes: [B, C], EA: 2.0e8{other}}}
loads:
  - {{node: C, force: [0.0, -60000.0], ramp: 0.5}}
"""


def test_an_elastic_rod_beside_a_yielding_one_is_not_saturated(tmp_path):
    """One rod yields at 10 kN, the other has no yield force: scaled to the yield force alone the
    elastic rod (tens of kN in the linear solution) saturated. The scale is the larger of the two:
    the elastic rod's linear peak, from the independent solver; with both rods yielding it stays
    the yield force."""
    path = tmp_path / "mixed.yaml"
    path.write_text(MIXED.format(weak=", yield_tension: 1.0e4, yield_compression: 1.0e4", other=""))
    model = build_model(load_scene(str(path)))
    N = statics.solve(model, F=model.external_force(1.0))["N"]
    bc = list(model.rod_ids).index("BC")
    assert abs(N[bc]) > 2e4                       # far beyond the other rod's 10 kN
    fmax, src = colour_scale_for(model, explain=True)
    assert src == "linear" and fmax == pytest.approx(abs(N[bc]), rel=1e-6)
    path.write_text(MIXED.format(weak=", yield_tension: 1.0e4, yield_compression: 1.0e4",
                                 other=", yield_tension: 2.0e4, yield_compression: 2.0e4"))
    both = build_model(load_scene(str(path)))
    assert colour_scale_for(both, explain=True) == (2.0e4, "yield")


PYRAMID = """format: fpm-scene/1
name: Pyramid with one weak leg
dimension: 3
simulation: {dt: auto, integrator: verlet, duration: 3.0}
materials:
  tube: {EA: 1.54e8, damping: 2.0e3, mass_per_length: 5.75}
  weak: {EA: 1.54e8, damping: 2.0e3, mass_per_length: 5.75, yield_compression: 3.0e4, yield_tension: 3.0e4}
particles:
  - {id: A, pos: [2.0, 2.0, 0.0], support: [x, y, z]}
  - {id: B, pos: [-2.0, 2.0, 0.0], support: [x, y, z]}
  - {id: C, pos: [-2.0, -2.0, 0.0], support: [x, y, z]}
  - {id: D, pos: [2.0, -2.0, 0.0], support: [x, y, z]}
  - {id: E, pos: [0.0, 0.0, 3.0], mass: 5.0}
rods:
  - {id: AE, nodes: [A, E], material: weak}
  - {id: BE, nodes: [B, E], material: tube}
  - {id: CE, nodes: [C, E], material: tube}
  - {id: DE, nodes: [D, E], material: tube}
loads:
  - {node: E, force: [20.0e3, 0.0, -80.0e3], ramp: 1.5}
"""


def test_an_elastic_rod_that_takes_a_yielded_rods_share_is_not_saturated(tmp_path):
    """Four legs to one apex, one yielding at 30 kN. Once it yields, the other three are
    statically determinate with its 30 kN applied: the apex's equilibrium (a 3×3 solve here, not
    the engine's event-to-event code) gives them more than their linear values, and the colour
    scale covers that (it stopped at the linear peak, then at the yield force, before)."""
    path = tmp_path / "pyramid.yaml"
    path.write_text(PYRAMID)
    model = build_model(load_scene(str(path)))
    x, ids = model.x0, list(model.rod_ids)
    e = {r: (x[4] - x[ids.index(r)]) / np.linalg.norm(x[4] - x[ids.index(r)]) for r in ids}
    # rod force N (tension +) pulls the apex towards the foot: Σ −N_r e_r + P = 0
    P = np.array([20.0e3, 0.0, -80.0e3])
    assert statics.solve(model, F=model.external_force(2.0))["N"][0] < -3.0e4   # the weak leg yields
    rest = ["BE", "CE", "DE"]
    A = np.column_stack([-e[r] for r in rest])
    N_rest = np.linalg.solve(A, -(P - (-3.0e4) * e["AE"]))
    linear_peak = np.abs(statics.solve(model, F=model.external_force(2.0))["N"][1:]).max()
    assert np.abs(N_rest).max() > linear_peak * 1.1
    from engine.analysis.collapse import forces_along_path
    path = forces_along_path(model, 1.0)          # λ = 0, the weak leg's yield, full load
    assert len(path) == 3
    assert path[-1] == pytest.approx(np.concatenate([[-3.0e4], N_rest]), rel=1e-9)
    fmax, src = colour_scale_for(model, explain=True)
    assert fmax == pytest.approx(np.abs(N_rest).max(), rel=1e-6)


def test_free_ball_drawn_true_structure_magnified_camera_fits_the_drawing(tmp_path):
    """A ball of 800 kg dropped on a Warren bridge, view.scale 20: the ball is drawn at its true
    position, the bridge's joints at rest + k × displacement with the display scale k lowered
    (and said) so that the contact reads true, and the 12 m bridge fills the drawing's width."""
    from render.frame import structural_mask
    from tests.picture_scenes import warren_ball
    scene = load_scene(warren_ball(tmp_path, scale=20))
    model = build_model(scene)
    from engine.run.runner import make_simulation, run, settings_for
    st = settings_for(scene, model, duration=0.7)            # the ball lands on T1 at ~0.6 s
    view = make_view(scene, model, size=(800, 500))
    r = FrameRenderer(model, view, st.effects)

    def keep(s):
        s.refresh()
        r.collect(s.get_state(), s.derived(), s.t)
    out = run(make_simulation(model, st), st, frame_every=max(1, int(0.02 / st.dt)), on_frame=keep)
    r.collect(out.state, out.derived, out.time)
    list(r.images())
    k = r.view.scale
    assert 1.0 <= k < 20.0 and "contacts" in r.view.scale_note
    fr = r.last_frame
    assert f"× {k:g}" in fr.legend and "contacts" in fr.legend
    x = out.state.x
    on = structural_mask(model)
    ball = model.particle_ids.index("ball")
    cam = r.camera
    discs = sorted(fr.discs, key=lambda d: -d[1])
    assert np.allclose(discs[0][0], cam.px(x[ball]), atol=0.01)            # the ball: true place
    assert abs(discs[0][1] - 0.3 * cam.scale) < 1e-6
    drawn = cam.px(model.x0[on] + k * (x[on] - model.x0[on]))
    got = np.array([d[0] for d in fr.nodes] + [d[0] for d in discs[1:]])
    for p in drawn:                                                          # every joint × k
        assert np.hypot(*(got - p).T).min() < 0.01
    x0, y0, x1, y1 = fr.layout.drawing
    span = cam.scale * float(np.ptp(model.x0[on, 0]))
    assert span > 0.5 * (x1 - x0)             # the bridge fills the drawing (80 px of 800 before)


def test_a_boom_far_from_yield_is_scaled_to_its_forces_not_its_yield(tmp_path):
    """Chords that yield at 900 kN carrying at most 141 kN: the scale is the 141 kN the loads reach
    (the independent solver's peak), no yield mark on the bar (900 kN is out of reach), and the
    root chords are drawn in full red / blue, not pale grey. A yield lesson keeps its yield force
    as the scale, marked on the bar."""
    from render.scale import yield_marks
    from tests.picture_scenes import cantilever_boom
    scene = load_scene(cantilever_boom(tmp_path))
    model = build_model(scene)
    N = statics.solve(model, F=model.external_force(1.0))["N"]
    assert abs(np.abs(N).max() - 141e3) < 1e3
    fmax, src = colour_scale_for(model, explain=True)
    assert src == "linear" and fmax == pytest.approx(np.abs(N).max(), rel=1e-6)
    assert yield_marks(model, fmax) == []
    view = make_view(scene, model, size=(800, 500), labels=False)
    r = FrameRenderer(model, view, infer_effects(model), "software")
    state = model.state()
    u = statics.solve(model, F=model.external_force(1.0))["u"]
    state.x[:] = model.x0 + u
    r.image(state, {"rod_force": N, "reaction": np.zeros_like(model.x0)}, 1.0)
    rods = r.last_frame.rods
    root = [k for k, rid in enumerate(model.rod_ids) if rid.startswith("C0")]
    from render.frame import force_colour
    # the drawn colours of the root chords (depth-ordered in the frame: match by colour value)
    want = {force_colour(N[k], fmax) for k in root}
    drawn = {tuple(c) for _, _, c, _, _ in rods}
    assert want <= drawn
    for k in root:
        c = np.array(force_colour(N[k], fmax))
        assert np.abs(c - np.array(NEUTRAL)).max() > 100          # full colour, not grey
    # a yield lesson: the yield force is the scale and it is marked, ± on the bar
    lesson = build_model(load("hyperstatic_lesson.yaml"))
    f2, src2 = colour_scale_for(lesson, explain=True)
    assert src2 == "yield" and f2 == pytest.approx(2.15e5)
    assert yield_marks(lesson, f2) == pytest.approx([-2.15e5, 2.15e5])


@pytest.mark.parametrize("which, n_rods, at_least", [("pratt_girder", 40, 38), ("howe_roof", 21, 21)])
def test_rod_labels_on_about_40_rods_at_800x500(tmp_path, which, n_rods, at_least):
    """Every rod labelled (a 21-rod Howe roof: 16 of 21 before; a 40-rod Pratt girder with
    crossed middle panels: 9 of 40 before, now at least 38): the smaller font, spots beside the
    rod and leader lines; the arrows' values and the reactions too, and still no overlap."""
    from tests import picture_scenes
    scene = load_scene(getattr(picture_scenes, which)(tmp_path))
    model = build_model(scene)
    assert model.n_rods == n_rods
    sol = statics.solve(model)
    state = model.state()
    state.x[:] = model.x0 + sol["u"]
    r = FrameRenderer(model, make_view(scene, model, size=(800, 500)), infer_effects(model), "software")
    r.image(state, {"rod_force": sol["N"], "reaction": sol["reaction"]}, 1.0)
    fr = r.last_frame
    assert len(fr.labels) >= at_least, (len(fr.labels), n_rods)
    _label_check(fr)
    values = [a for a in fr.arrows if a[3]]
    assert sum(1 for b in fr.boxes if b[4] == "arrow") == len(values)      # every arrow value placed
    for (a, b) in fr.leaders:                       # a leader runs from its box to its rod
        assert np.hypot(*(np.asarray(b) - np.asarray(a))) > 0


def test_window_text_uses_the_frames_placement_and_stays_off_the_panel(tmp_path):
    """The window's text layer: every rod of the Pratt truss labelled (it drew none: the labels
    were never placed), arrow values and node ids placed without overlap, every text (the colour
    bar's tick values too) left of the panel; the panel's lines wrapped to its width."""
    from engine.session.commands import Session
    import render.window.canvas as live
    from render.frame import build_frame
    from render.window import ViewerApp
    from render.window.draw2d import PANEL
    from render.window.panel import PANEL_CHAR_PX, wrap_lines
    from tests.conftest import simulate
    scene = load("pratt_bridge.yaml")
    model, st, out = simulate(scene)
    app = ViewerApp(Session(model), make_view(scene, model, None, (600, 500)), scene.name, size=(880, 500))
    app.node_ids = True
    view = app.view
    view.node_ids = True
    fr = build_frame(model, out.state, out.derived, view, app.camera, app.fmax, out.time, effects=st.effects)
    P = app.camera.px(out.state.x)
    items = app.text_items(fr, P)
    boxed = [it for it in items if it[0] == "boxed"]
    assert len(boxed) == model.n_rods
    assert sum(1 for it in items if it[2] in model.particle_ids) == model.n_particles
    boxes = []
    for kind, (x, y), txt, rgb, size, anchor in items:
        l, t, r, b = live.get_font(size).getbbox(txt)
        w, h = r - l, b - t
        x0 = x - w / 2 if anchor == "c" else x - w if anchor == "r" else x
        y0 = y - h / 2
        assert x0 + w <= app.cw, (txt, x0 + w, app.cw)           # nothing under the panel
        if kind == "boxed" or txt in model.particle_ids or txt.endswith(" kN"):
            boxes.append((x0, y0, x0 + w, y0 + h, txt))
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)
    chars = app.wrap_chars()
    assert chars * PANEL_CHAR_PX <= PANEL[2] * app.W - 40
    line = "force error vs linear solution: once the loads are fully applied and the structure is at rest"
    assert all(len(x) <= chars for x in wrap_lines(line, chars)) and len(wrap_lines(line, chars)) > 1
