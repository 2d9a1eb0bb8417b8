"""Renderer: pixels show what they must (tension red, compression blue, yielding highlighted),
frames move, the GIF has the expected frames and timing, and both backends agree."""
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from engine.model.model import build_model
from engine.model.model import yielded
from engine.run.runner import make_simulation, run, settings_for
from render.beams_draw import DIAGRAM
from render.frame import LOAD, REACTION, YIELD_HALO
from tests.conftest import ROOT, load, scene_path
from tools import cli
from render.animation import FrameRenderer, make_view


def render_state(name, duration=None, backend="software", labels=False):
    scene = load(name)
    model = build_model(scene)
    st = settings_for(scene, model, duration=duration)
    sim = make_simulation(model, st)
    out = run(sim, st)
    view = make_view(scene, model, size=(800, 500), labels=labels)
    r = FrameRenderer(model, view, st.effects, backend)
    im = r.image(out.state, out.derived, out.time)
    return model, out, r, im


def pixel_at(im, r, model, out, rod, frac=0.3):
    i, j = model.rod_nodes[rod]
    x = model.x0 + r.view.scale * (out.state.x - model.x0)
    p = r.camera.px(x[i] + frac * (x[j] - x[i]))
    return np.array(im.getpixel((int(round(p[0])), int(round(p[1])))))


def dominant(rgb):
    return "red" if rgb[0] > rgb[2] + 60 else "blue" if rgb[2] > rgb[0] + 60 else "other"


@pytest.mark.parametrize("backend", ["software", "raster"])
def test_tension_red_compression_blue(backend):
    model, out, r, im = render_state("pratt_bridge.yaml", backend=backend)
    F = out.derived["rod_force"]
    for k, f in enumerate(F):
        if abs(f) > 0.3 * np.abs(F).max():
            got = dominant(pixel_at(im, r, model, out, k))
            assert got == ("red" if f > 0 else "blue"), (model.rod_ids[k], f, got)


def test_yielded_rod_is_highlighted():
    model, out, r, im = render_state("hyperstatic_square.yaml", duration=2.0)  # end of the ramp
    cd = model.rod_ids.index("CD")
    assert yielded(model, out.derived["rod_force"])[cd]
    # just beside the rod's line: the halo colour
    i, j = model.rod_nodes[cd]
    x = model.x0 + r.view.scale * (out.state.x - model.x0)
    a, b = r.camera.px(x[i]), r.camera.px(x[j])
    c = a + 0.3 * (b - a)
    n = np.array([-(b - a)[1], (b - a)[0]]) / np.hypot(*(b - a))
    w = r.camera.width / 110 * 2
    found = False
    for off in np.arange(w / 2, w / 2 + 6, 1.0):
        p = c + n * off
        px = np.array(im.getpixel((int(round(p[0])), int(round(p[1])))))
        found |= bool(np.abs(px - np.array(YIELD_HALO)).max() < 40)
    assert found
    # an elastic rod has no halo
    ab = model.rod_ids.index("AB")
    assert not yielded(model, out.derived["rod_force"])[ab] and out.state.eps_p[ab] == 0


def test_gif_frames_timing_and_motion(tmp_path):
    gif, frames = tmp_path / "a.gif", tmp_path / "f"
    assert cli.main(["render", scene_path("hyperstatic_square.yaml"), "-o", str(gif), "--frames-dir",
                     str(frames), "--frames", "12", "--fps", "10", "--duration", "2.0", "--size", "400x300"]) == 0
    im = Image.open(gif)
    assert im.n_frames == 12 and im.info["duration"] == 100 and im.size == (400, 300)
    pngs = sorted(os.listdir(frames))
    assert len(pngs) == 12
    first = np.asarray(Image.open(frames / pngs[0]).convert("L"), float)
    last = np.asarray(Image.open(frames / pngs[-1]).convert("L"), float)
    assert first.std() > 10 and last.std() > 10          # nothing blank
    assert np.abs(first - last).mean() > 1.0             # the structure moved / forces changed


def test_a_frame_gif_keeps_the_colours_its_png_frames_have(tmp_path):
    # the GIF's one shared palette must hold every colour a frame draws: the moment diagram's
    # brown was missing and came out as the tension red in every frame GIF
    gif, frames = tmp_path / "c.gif", tmp_path / "f"
    assert cli.main(["render", scene_path("propped_cantilever.yaml"), "-o", str(gif), "--frames-dir",
                     str(frames), "--frames", "2", "--duration", "0.5", "--size", "400x300"]) == 0
    png = np.asarray(Image.open(frames / sorted(os.listdir(frames))[-1]).convert("RGB"))
    im = Image.open(gif)
    im.seek(im.n_frames - 1)
    out = np.asarray(im.convert("RGB"))
    drawn = {tuple(c) for c in np.unique(png.reshape(-1, 3), axis=0)}
    assert DIAGRAM in drawn
    for colour in (DIAGRAM, LOAD, REACTION):
        assert colour in drawn
        where = np.all(png == colour, axis=2)        # (the lines' antialiased edges may round to it too)
        assert np.all(out[where] == colour), colour


def test_a_static_mode_scene_renders_its_equilibrium_not_the_unloaded_start(tmp_path):
    # static mode relaxes in pseudo-time (t stays 0): the animation is the equilibrium it reached
    import yaml
    doc = yaml.safe_load(open(scene_path("two_bar.yaml")))
    doc["simulation"] = {"mode": "static", "stop": "equilibrium", "tolerance": 1e-8}
    path = tmp_path / "static.yaml"
    path.write_text(yaml.safe_dump(doc))
    frames = tmp_path / "f"
    assert cli.main(["render", str(path), "-o", str(tmp_path / "s.gif"), "--frames-dir", str(frames),
                     "--size", "400x300"]) == 0
    first = np.asarray(Image.open(frames / sorted(os.listdir(frames))[0]).convert("RGB"))
    # the supports' reactions are drawn (purple), as they are only under load; none at the start
    assert np.all(first == REACTION, axis=2).sum() > 50


def test_render_refuses_bad_arguments(tmp_path, capsys):
    assert cli.main(["render", scene_path("two_bar.yaml"), "-o", str(tmp_path / "x.png")]) == 2
    assert cli.main(["render", scene_path("two_bar.yaml"), "-o", str(tmp_path / "x.gif"), "--size", "huge"]) == 2
    assert not (tmp_path / "x.gif").exists()


GGUI_SCRIPT = r"""
import sys, numpy as np
sys.path.insert(0, {root!r})
from tools.backend import init; init("cpu")
from tests.test_render import render_state
_, _, _, soft = render_state("pratt_bridge.yaml", backend="software")
_, _, _, gg = render_state("pratt_bridge.yaml", backend="ggui")
a = np.asarray(soft.convert("L").resize((80, 50)), float)
b = np.asarray(gg.convert("L").resize((80, 50)), float)
print("CORR", np.corrcoef(a.ravel(), b.ravel())[0, 1], "STD", b.std())
"""


@pytest.mark.heavy     # the GGUI renderer on Vulkan (lavapipe), in a second process
def test_ggui_and_software_backends_agree():
    from render.ggui import vulkan_available
    if not vulkan_available():
        pytest.skip("no Vulkan here (install libvulkan1 mesa-vulkan-drivers to run the GGUI backend)")
    p = subprocess.run([sys.executable, "-c", GGUI_SCRIPT.format(root=ROOT)], capture_output=True,
                       text=True, timeout=240, cwd=str(ROOT))
    assert p.returncode == 0, p.stderr[-2000:]
    line = [l for l in p.stdout.splitlines() if l.startswith("CORR")][0].split()
    corr, std = float(line[1]), float(line[3])
    assert std > 5 and corr > 0.8, line


def test_vectorised_colours_match_the_map():
    from render.frame import force_colour, force_colours
    F = np.linspace(-3, 3, 2001)
    got = force_colours(F, 2.0)
    ref = np.array([force_colour(f, 2.0) for f in F])
    assert np.abs(got - ref).max() <= 2     # a 1024-entry table: within 2/255 of the exact map
