"""The 3D window (render/window/app3d.py, render/orbit.py): the orbit camera against GGUI's own
camera matrices, picking, dragging in the view plane, 3D edits and saving on a live Session, and
the real window under Xvfb (opens, orbits with an xdotool drag, the screenshot shows the whole
structure)."""
import math
import shutil

import numpy as np
import pytest
import yaml

from engine.session.commands import Session
from engine.model.model import build_model
from tests.conftest import load, scene_path


def app3d(name="tripod.yaml"):
    from render.animation import make_view
    from render.window.app3d import ViewerApp3D
    sc = load(name)
    m = build_model(sc)
    return ViewerApp3D(Session(m, requested_effects=sc.effects), make_view(sc, m, None, (870, 720)),
                       sc.name, size=(1280, 720))


def test_orbit_camera_projects_as_the_ggui_camera_and_fits_at_every_azimuth():
    """project() against ti.ui.Camera's view and projection matrices (row vectors, Vulkan NDC)
    after an orbit, a pan and a zoom; the target sits at the canvas centre; a fitted structure
    stays inside the canvas seen from any azimuth."""
    from render.ggui import vulkan_available
    from render.orbit import OrbitCamera
    m = build_model(load("transmission_tower.yaml"))
    c = OrbitCamera(1280, 720, 870, azimuth=60, elevation=20)
    c.fit(m.x0)
    assert np.allclose(c.project(c.target)[0], [[435, 360]], atol=1e-6)
    for az in range(0, 360, 30):
        c.azimuth = az
        P, z = c.project(m.x0)
        assert (z > 0).all() and P[:, 0].min() > 0 and P[:, 0].max() < 870 and P[:, 1].min() > 0 and P[:, 1].max() < 720
    c.orbit(37, -11)
    c.pan(20, 5)
    c.zoom(0.8)
    assert c.elevation == pytest.approx(20 - 0.4 * 11)
    if not vulkan_available():
        pytest.skip("no Vulkan: ti.ui.Camera cannot be made")
    import taichi as ti
    cam = ti.ui.Camera()
    c.apply(cam)
    V, Pm = np.array(cam.get_view_matrix()), np.array(cam.get_projection_matrix(1280 / 720))
    clip = np.c_[m.x0, np.ones(m.n_particles)] @ V @ Pm
    ndc = clip[:, :3] / clip[:, 3:]
    ggui = np.c_[(ndc[:, 0] + 1) / 2 * 1280, (1 - ndc[:, 1]) / 2 * 720]
    assert np.abs(ggui - c.project(m.x0)[0]).max() < 1e-2      # [px] (GGUI computes in f32)
    # the view-plane point under a particle's pixel is that particle
    px, py = c.project(m.x0[5])[0][0]
    assert np.allclose(c.view_plane_point(px, py, m.x0[5]), m.x0[5], atol=1e-9)


def test_pick_drag_pin_load_undo_and_save_in_3d(tmp_path):
    app = app3d()
    s, m = app.s, app.s.model
    lay = app.layout_record()
    D = lay["particles"]["D"]
    cursor = lambda x, y: (x / app.W, 1 - y / app.H)
    assert app.pick(D[0] + 5, D[1] - 5) == ("particle", 3)
    ad = lay["rods"]["AD"]
    assert app.pick(*ad) == ("rod", 0)
    assert app.pick(20, 700) is None
    # a drag of D 40 px right moves it in the view plane: it stays at its depth, under the cursor
    app.on_click(cursor(*D))
    assert s.grab is not None and s.selection == ("particle", 3)
    app.on_drag(cursor(D[0] + 40, D[1]))
    xd = app.drawn()[3]
    P, z = app.cam.project(xd)
    assert np.allclose(P[0], [D[0] + 40, D[1]], atol=1e-6)
    _, z0 = app.cam.project(m.x0[3])
    assert z[0] == pytest.approx(z0[0], rel=1e-9)
    app.end_drag()
    assert s.grab is None
    app.on_click(cursor(*app.layout_record()["particles"]["C"]))     # a click without a move
    app.end_drag()
    assert s.grab is None and not np.any(s.state().v[2])
    # empty space: a drag orbits (no edit)
    az = app.cam.azimuth
    app.on_click(cursor(20, 700))
    app.on_drag(cursor(70, 700))
    app.end_drag()
    assert app.cam.azimuth == pytest.approx((az - 0.4 * 50) % 360)
    t0 = app.cam.target.copy()                                    # a right / shift drag pans
    app.on_click(cursor(20, 700), pan=True)
    app.on_drag(cursor(60, 700))
    app.end_drag()
    right = app.cam.basis()[0]
    assert np.allclose(app.cam.target - t0, -40 * 2 * app.cam.half_height() / app.H * right)
    app.on_key("Right")
    assert app.cam.azimuth == pytest.approx((az - 20 + 10) % 360)
    d0 = app.cam.distance
    app.on_key("+")
    assert app.cam.distance == pytest.approx(d0 / 1.25)
    # pin D in x, y and z; a 3D load on it; a support toggled by the panel's key; undo both
    s.select(("particle", 3))
    app.on_key("f")
    assert s.model.support[3].tolist() == [True, True, True]
    app.on_key("z")
    assert s.model.support[3].tolist() == [False, False, False]
    s.set_particle(0, "support_z", False)
    assert s.model.support[0].tolist() == [True, True, False]
    s.set_load_force(0, [1e3, 2e3, -3e4])
    assert s.model.load_force[0].tolist() == [1e3, 2e3, -3e4]
    s.add_load(3, -1e4 * np.eye(3)[-1])
    app.out_dir = str(tmp_path)
    app.on_key("w")
    doc = yaml.safe_load(open(tmp_path / "edited_scene.yaml"))
    assert doc["dimension"] == 3
    pos = {p["id"]: p["pos"] for p in doc["particles"]}
    assert len(pos["D"]) == 3 and np.allclose(pos["A"], m.x0[0])
    assert [p.get("support") for p in doc["particles"]][:3] == [["x", "y"], ["x", "y", "z"], ["x", "y", "z"]]
    assert doc["loads"][-1]["force"] == [0.0, -0.0, -1e4] or doc["loads"][-1]["force"] == [0.0, 0.0, -1e4]
    from engine.model.scene import parse_scene
    back = build_model(parse_scene(doc, "edited_scene.yaml"))
    assert back.dim == 3 and back.support[0].tolist() == [True, True, False]
    assert math.isfinite(float(np.abs(back.x0).sum()))


@pytest.mark.heavy     # Xvfb and a real `fpm view` (tests/test_window.py's tier)
def test_the_3d_window_opens_orbits_and_shows_the_structure(tmp_path):
    """Xvfb + xdotool: the tripod's window opens, an xdotool drag on empty canvas turns the
    azimuth by 0.4°/px (the camera event), a click on the apex selects it, Esc writes a
    screenshot in which every particle is drawn (dark node pixels at its logged pixel) inside
    the canvas, and the rods are drawn (grey or coloured pixels between the joints)."""
    if not (shutil.which("Xvfb") and shutil.which("xdotool")):
        pytest.skip("needs Xvfb and xdotool")
    from tests.test_window import Window
    w = Window(tmp_path, [scene_path("tripod.yaml")])
    try:
        lay = w.layout
        assert lay["camera"]["azimuth"] == pytest.approx(60.0)
        assert w.wait("ready", timeout=30)            # the first frame (kernel compiles) is on screen
        w.xdo("mousemove", "--window", w.wid, "120", "660", pause=0.3)
        w.xdo("mousedown", "1", pause=0.3)
        for k in range(1, 6):
            w.xdo("mousemove", "--window", w.wid, str(120 + 30 * k), "660", pause=0.2)
        w.xdo("mouseup", "1", pause=0.2)
        assert w.wait("camera", 1, timeout=10)
        cam = w.events("camera")[-1]
        assert cam["azimuth"] == pytest.approx((60.0 - 0.4 * 150) % 360, abs=0.4 * 35)   # the last move may be missed
        assert cam["azimuth"] != pytest.approx(60.0, abs=5)
        D = cam["particles"]["D"]
        w.click(*D)
        assert w.wait("select", where=lambda e: e["item"] == ["particle", "D"])
        w.key("Escape")
        out, err = w.app.communicate(timeout=30)
        assert w.app.returncode == 0, err[-2000:]
        from PIL import Image
        im = np.asarray(Image.open(w.shot).convert("RGB"), float)
        H, W = im.shape[:2]
        cw = int(lay["panel_x"])
        canvas = im[:, :cw]
        assert canvas.std() > 20
        exit_ = w.events("exit")[0]
        parts = exit_["layout"]["particles"]
        for pid, (x, y) in parts.items():
            assert 10 < x < cw - 10 and 10 < y < H - 10, (pid, x, y)       # not clipped
            x, y = int(round(x)), int(round(y))
            patch = canvas[max(y - 4, 0):y + 5, max(x - 4, 0):x + 5]
            assert (patch.sum(axis=2) < 300).any(), pid                    # a node is drawn there
        a, b = np.array(parts["A"]), np.array(parts["D"])                   # rod AD: not white along it
        for t in (0.3, 0.5, 0.7):
            x, y = np.rint(a + t * (b - a)).astype(int)
            assert (canvas[y - 3:y + 4, x - 3:x + 4].sum(axis=2) < 700).any()
    finally:
        w.close()


def test_build_on_the_work_plane_in_3d():
    """Build mode: a click on empty space adds a particle where the ray meets the work plane
    (z of the lowest joints; it projects back under the cursor, or onto a grid point within the
    snap radius), a click on a particle then on empty space chains a rod at that particle's
    height; undo removes both."""
    from render.window.draw2d import SNAP_PX
    app = app3d()
    s = app.s
    cursor = lambda x, y: (x / app.W, 1 - y / app.H)
    app.on_key("b")
    assert app.build_mode
    app.on_click(cursor(150, 600))
    assert s.model.n_particles == 5
    n1 = s.model.x0[4]
    assert n1[2] == 0.0
    P, _ = app.cam.project(n1)
    assert np.hypot(P[0, 0] - 150, P[0, 1] - 600) <= SNAP_PX + 1e-9
    D = app.layout_record()["particles"]["D"]
    app.on_click(cursor(*D))                       # a rod from D ...
    assert app.pending_rod == 3
    app.on_click(cursor(700, 250))                 # ... to a new particle at D's height
    assert s.model.n_particles == 6 and s.model.n_rods == 4
    assert s.model.x0[5][2] == pytest.approx(3.0)
    assert s.model.rest_length[3] == pytest.approx(np.linalg.norm(s.model.x0[5] - s.model.x0[3]))
    for _ in range(3):
        app.on_key("z")
    assert s.model.n_particles == 4 and s.model.n_rods == 3
