"""The 3D camera (render/camera3d.py): projection, depth order, fitting, the orbit, and a
software-rendered picture of a 3D model in states made with the direct-stiffness solution."""
import numpy as np
import pytest

from engine.analysis import statics
from engine.model.model import State, build_model
from engine.model.scene import load_scene, parse_scene
from render.animation import FrameRenderer, make_view
from render.camera3d import Camera3D, build_frame3d, fit
from tests.conftest import scene_path


def test_projection_axes():
    cam = Camera3D(azimuth=0.0, elevation=0.0)            # the eye on +x, looking towards −x
    assert np.allclose(cam.project([[0, 1, 0], [0, 0, 1], [1, 0, 0]]), [[1, 0], [0, 1], [0, 0]])
    assert cam.depth([[1, 0, 0]])[0] == pytest.approx(-1.0)    # +x is nearer the eye
    cam = Camera3D(azimuth=37.0, elevation=23.0, orbit=90.0)
    for frac in (0.0, 0.4):
        r, u, b = cam.basis(frac)
        assert np.allclose(np.array([r, u, b]) @ np.array([r, u, b]).T, np.eye(3), atol=1e-15)
        assert np.dot(np.cross(r, u), b) == pytest.approx(1.0)      # right-handed
        assert u[2] > 0                                            # z up on the screen
    # orthographic: a displacement magnified in 3D projects to the magnified projection
    X, U = np.random.default_rng(1).standard_normal((2, 5, 3))
    assert np.allclose(cam.project(X + 40 * U), cam.project(X) + 40 * cam.vectors(U), atol=1e-12)


def two_rods():
    """Two crossing rods, one nearer the eye (x = +1) than the other (x = −1)."""
    doc = {"format": "fpm-scene/1", "dimension": 3, "materials": {"s": {"EA": 1e6, "mass_per_length": 1}},
           "particles": [{"id": "A", "pos": [1, -1, 0], "support": "pin"}, {"id": "B", "pos": [1, 1, 1]},
                         {"id": "C", "pos": [-1, 1, 0], "support": "pin"}, {"id": "D", "pos": [-1, -1, 1]}],
           "rods": [{"id": "near", "nodes": ["A", "B"], "material": "s"},
                    {"id": "far", "nodes": ["C", "D"], "material": "s"}]}
    sc = parse_scene(doc, "x.yaml")
    return sc, build_model(sc)


@pytest.mark.parametrize("azimuth, last", [(0.0, "near"), (180.0, "far")])
def test_nearer_rods_are_drawn_over_farther_ones(azimuth, last):
    sc, m = two_rods()
    view = make_view(sc, m)
    cam = Camera3D.for_model(m, {"azimuth": azimuth, "elevation": 0.0})
    camera = fit(m, view, cam)
    F = np.array([5e3, -5e3])                  # near in tension (red), far in compression (blue)
    fr = build_frame3d(m, m.state(), {"rod_force": F, "reaction": np.zeros((4, 3))}, view, camera, cam,
                       5e3, 0.0, effects=("rods",))
    red = fr.rods[-1][2][0] > fr.rods[-1][2][2]
    assert red == (last == "near") and fr.depth_order
    assert len(fr.supports) == 2 and all(len(pts) >= 3 for pts, _ in fr.supports)


def solved_frames(name, n=3, scale=None, camera=None):
    sc = load_scene(scene_path(name))
    if camera is not None:
        sc.view["camera"] = camera
    m = build_model(sc)
    s = statics.solve(m)
    view = make_view(sc, m, scale, (640, 400))
    r = FrameRenderer(m, view, ("rods", "loads"), "auto")
    for k in range(n):
        f = k / (n - 1)
        r.collect(State(m.x0 + f * s["u"], np.zeros_like(m.x0), np.zeros(m.n_rods), f),
                  {"rod_force": f * s["N"], "reaction": f * s["reaction"]}, f)
    return m, s, r, list(r.images())


def test_tripod_picture_shows_the_structure_inside_the_drawing():
    m, s, r, ims = solved_frames("tripod.yaml")
    assert r.backend == "software"
    a = np.asarray(ims[-1].convert("RGB")).astype(int)
    x0, y0, x1, y1 = r.last_frame.layout.drawing
    # every joint (drawn, magnified) lies inside the drawing region: nothing clipped
    P = r.camera.px(r.cam3d.project(m.x0 + r.view.scale * s["u"]))
    assert (P[:, 0] > x0).all() and (P[:, 0] < x1).all() and (P[:, 1] > y0).all() and (P[:, 1] < y1).all()
    # the legs are in compression: blue rod pixels, no red ones, in the drawing
    d = a[int(y0):int(y1), int(x0):int(x1)]
    blue = (d[..., 2] > 150) & (d[..., 0] < 110)
    red = (d[..., 0] > 150) & (d[..., 2] < 110) & (d[..., 1] < 110)
    assert blue.sum() > 500 and red.sum() == 0
    fr = r.last_frame
    assert len(fr.supports) == 3 and "azimuth 60°" in fr.legend
    assert {a[3] for a in fr.arrows if a[3] in ("x", "y", "z")} == {"x", "y", "z"}   # the axis triad
    # the load's arrow carries its true magnitude (20.1 kN), not its projection
    assert any(a[3] == "20.1 kN" for a in fr.arrows)


def test_orbit_turns_the_view_over_the_animation():
    m, s, r, ims = solved_frames("tripod.yaml", n=4, camera={"azimuth": 0.0, "elevation": 20.0,
                                                               "distance": None, "orbit": 90.0})
    assert "azimuth 90°" in r.last_frame.legend
    a0, a1 = (np.asarray(im.convert("RGB")).astype(int) for im in (ims[0], ims[-1]))
    assert np.abs(a0 - a1).sum() > 0


def test_check_png_of_a_3d_mechanism(tmp_path):
    """`fpm check --png` draws a 3D scene's modes through the 3D camera: the apex of two legs
    turns about the line of their pins (along x), so its arrow is drawn and the picture is not blank."""
    from tools import cli
    s = tmp_path / "legs.yaml"
    s.write_text("format: fpm-scene/1\ndimension: 3\nmaterials: {s: {EA: 1.0e6, mass_per_length: 1}}\n"
                 "particles:\n  - {id: A, pos: [0, 0, 0], support: pin}\n  - {id: B, pos: [2, 0, 0], support: pin}\n"
                 "  - {id: D, pos: [1, 0.5, 2]}\nrods:\n  - {id: AD, nodes: [A, D], material: s}\n"
                 "  - {id: BD, nodes: [B, D], material: s}\n")
    png = tmp_path / "m.png"
    assert cli.main(["check", str(s), "--png", str(png)]) == 0
    from PIL import Image
    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    orange = (a[..., 0] > 180) & (a[..., 1] > 60) & (a[..., 1] < 140) & (a[..., 2] < 80)
    assert orange.sum() > 50


def test_far_supports_are_drawn_under_nearer_rods():
    """A support's glyph takes its place in the depth order: after the rods farther than its
    joint, before the nearer ones (drawn last, the dome's far-side pins hid the front rods)."""
    from render.software import draw_geometry
    m, s, r, ims = solved_frames("geodesic_dome.yaml", n=2)
    fr = r.last_frame
    xd = m.x0 + r.view.scale * s["u"]
    frac = 1.0 if r.cam3d.orbit else 0.0
    z = r.cam3d.depth(xd, frac)
    held = np.flatnonzero(m.support.any(axis=1))
    drawn = sorted(range(m.n_rods), key=lambda k: -(z[m.rod_nodes[k, 0]] + z[m.rod_nodes[k, 1]]))
    zr = np.array([0.5 * (z[m.rod_nodes[k, 0]] + z[m.rod_nodes[k, 1]]) for k in drawn])
    assert len(fr.support_slots) == len(held) == 10
    for i, slot in zip(held, fr.support_slots):
        assert (zr[:slot] >= z[i]).all() and (zr[slot:] < z[i]).all()
    assert sum(0 < k < m.n_rods for k in fr.support_slots) >= 5            # amid the rods
    new = np.asarray(draw_geometry(fr)).astype(int)
    fr.support_slots = None                                   # the old order: every glyph last
    old = np.asarray(draw_geometry(fr)).astype(int)
    diff = np.abs(new - old).sum(axis=2) > 0
    assert diff.sum() > 100
    assert (new[diff].min(axis=1) < 235).mean() > 0.5         # where they differ: rods now, not a white glyph
