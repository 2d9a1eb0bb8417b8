"""The animation as a web page (`fpm render SCENE -o page.html`, docs/pictures.md): its embedded
`fpm-frames/1` data, escaping of scene text, and the page in a real headless browser (Debian's
chromium: ready mark, slider, tooltip, screenshot)."""
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from engine.model.model import build_model
from engine.model.scene import load_scene
from render.frame import structural_mask
from tests.conftest import scene_path, simulate
from tests.picture_scenes import warren_ball
from tools import cli

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_browser = pytest.mark.skipif(CHROMIUM is None, reason="no chromium (tools/system_deps.sh installs "
                                                            "Debian's chromium as root)")


def render_page(scene, out, *extra):
    assert cli.main(["render", scene, "-o", str(out), *extra]) == 0
    return str(out)


def blocks(page):
    """The page's JSON blocks, parsed: {"fpm-frames": …, "fpm-view": …}."""
    text = open(page, encoding="utf-8").read()
    found = re.findall(r'<script type="application/json" id="([\w-]+)">(.*?)</script>', text, re.S)
    return {k: json.loads(v) for k, v in found}, text


def browser(page, fragment="", shot=None, size=(900, 720)):
    """The DOM after the page's scripts ran (virtual time), and a screenshot when `shot` is given."""
    url = "file://" + os.path.abspath(page) + (("#" + fragment) if fragment else "")
    base = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--virtual-time-budget=3000", "--user-data-dir=" + os.path.join(os.path.dirname(page), "chromium-profile")]
    dom = subprocess.run(base + ["--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    if shot:
        subprocess.run(base + [f"--screenshot={shot}", f"--window-size={size[0]},{size[1]}", url],
                       capture_output=True, timeout=120)
    return dom


def body_attrs(dom):
    m = re.search(r"<body([^>]*)>", dom)
    assert m, dom[:500]
    return dict(re.findall(r'([\w-]+)="([^"]*)"', m.group(1)))


def test_the_page_embeds_the_frames_as_drawn(tmp_path):
    """fpm-frames/1 exactly: times, particles as drawn (the structure's displacement × the display
    scale about its rest shape, the free ball at its true place), rods with their forces; the last
    frame is the run's end state (an independent run of the same scene, same duration)."""
    path = warren_ball(tmp_path, scale=20)
    page = render_page(path, tmp_path / "ball.html", "--duration", "0.9")
    data, text = blocks(page)
    fr = data["fpm-frames"]
    assert set(fr) == {"format", "times", "particles", "rods", "display_scale"}
    assert fr["format"] == "fpm-frames/1"
    T = fr["times"]
    assert T[0] == 0.0 and abs(T[-1] - 0.9) < 1e-3 and all(b > a for a, b in zip(T, T[1:]))
    scene = load_scene(path)
    model = build_model(scene)
    assert list(fr["particles"]) == model.particle_ids and list(fr["rods"]) == model.rod_ids
    for rid, (a, b) in zip(model.rod_ids, model.rod_nodes):
        assert fr["rods"][rid]["nodes"] == [model.particle_ids[a], model.particle_ids[b]]
        assert len(fr["rods"][rid]["force"]) == len(T)
    k = fr["display_scale"]
    # the ball meets the joint T1: the scale is lowered from 20 so that the contact reads true
    assert 1.0 <= k < 20.0
    assert "contacts" in data["fpm-view"]["scale_note"]
    _, _, out = simulate(scene, duration=0.9)
    x = out.state.x
    drawn = np.array([fr["particles"][p][-1] for p in model.particle_ids])
    on = structural_mask(model)
    ball = model.particle_ids.index("ball")
    assert not on[ball]
    size = float(np.ptp(model.x0, axis=0).max())
    assert np.allclose(drawn[ball], x[ball], atol=2e-6 * size)                       # true place
    assert np.allclose(drawn[on], model.x0[on] + k * (x[on] - model.x0[on]), atol=2e-6 * size)
    u = np.abs(x[on] - model.x0[on]).max()
    assert k * u > 10 * 2e-6 * size          # the magnification is visible in the comparison
    F = np.array([fr["rods"][r]["force"][-1] for r in model.rod_ids])
    assert np.allclose(F, out.derived["rod_force"], rtol=1e-5, atol=1e-3 * np.abs(F).max())
    assert "<script src" not in text and "http://" not in text and "https://" not in text   # no network


NASTY = "</script><script>document.body.setAttribute('data-pwned', '1')</script>"


def nasty_scene(folder):
    """The two-bar truss with a name, description, particle and rod ids that are markup."""
    text = open(scene_path("two_bar.yaml"), encoding="utf-8").read()
    doc = __import__("yaml").safe_load(text)
    doc["name"] = "</script><script>alert(1)</script>"
    doc["description"] = NASTY + " & <b>bold</b> <!-- comment"
    old = doc["particles"][-1]["id"]
    new = "<img src=x onerror=\"document.body.setAttribute('data-pwned','2')\">"
    doc["particles"][-1]["id"] = new
    for r in doc["rods"]:
        r["nodes"] = [new if n == old else n for n in r["nodes"]]
    for ld in doc.get("loads", []):
        if ld["node"] == old:
            ld["node"] = new
    doc["rods"][0]["id"] = "</script><b>rod</b>"
    path = os.path.join(folder, "nasty.yaml")
    with open(path, "w", encoding="utf-8") as fh:
        __import__("yaml").safe_dump(doc, fh, allow_unicode=True)
    return path, doc, new


def test_scene_text_is_data_not_markup(tmp_path):
    path, doc, new = nasty_scene(tmp_path)
    page = render_page(path, tmp_path / "nasty.html", "--duration", "0.2")
    data, text = blocks(page)
    assert text.count("<script") == 3 and text.count("</script>") == 3     # no block closed early
    assert data["fpm-view"]["title"] == doc["name"] and data["fpm-view"]["description"] == doc["description"]
    assert new in data["fpm-frames"]["particles"] and "</script><b>rod</b>" in data["fpm-frames"]["rods"]
    assert "<title>&lt;/script&gt;&lt;script&gt;alert(1)&lt;/script&gt;</title>" in text
    again = render_page(path, tmp_path / "again.html", "--duration", "0.2")      # same input, same bytes
    assert open(again, "rb").read() == open(page, "rb").read()


@needs_browser
def test_scene_text_shows_as_text_in_the_browser(tmp_path):
    path, doc, new = nasty_scene(tmp_path)
    page = render_page(path, tmp_path / "nasty.html", "--duration", "0.2")
    dom = browser(page, "hover=node:" + new)
    attrs = body_attrs(dom)
    assert attrs.get("data-fpm-ready") == "true" and "data-pwned" not in attrs and "data-fpm-error" not in attrs
    assert '<div id="fpm-title">&lt;/script&gt;&lt;script&gt;alert(1)&lt;/script&gt;</div>' in dom
    assert "&lt;b&gt;bold&lt;/b&gt;" in dom and "<b>" not in dom and "<img" not in dom
    tip = re.search(r'<div id="fpm-tip"[^>]*>(.*?)</div>', dom, re.S).group(1)
    assert "&lt;img src=x" in tip and "displacement" in tip and "mm" in tip


@needs_browser
def test_the_page_in_a_browser_plays_and_its_slider_moves(tmp_path):
    page = render_page(scene_path("pratt_bridge.yaml"), tmp_path / "pratt.html")
    data, _ = blocks(page)
    fr, v = data["fpm-frames"], data["fpm-view"]
    n = len(fr["times"])
    first = tmp_path / "first.png"
    dom0 = browser(page, "frame=0", shot=first)
    a0 = body_attrs(dom0)
    assert a0.get("data-fpm-ready") == "true" and a0.get("data-fpm-frame") == "0"
    last = tmp_path / "last.png"
    dom1 = browser(page, "frame=last&hover=rod:U1L2", shot=last)
    a1 = body_attrs(dom1)
    assert a1.get("data-fpm-ready") == "true" and a1.get("data-fpm-frame") == str(n - 1)
    assert f'value="{n - 1}"' in re.search(r'<input id="fpm-slider"[^>]*>', dom1).group(0) or \
        f"({n} / {n})" in dom1
    assert f"t = {fr['times'][-1]:.3f} s" in dom1
    tip = re.search(r'<div id="fpm-tip"[^>]*>(.*?)</div>', dom1, re.S).group(1)
    N = fr["rods"]["U1L2"]["force"][-1]
    assert "rod U1L2" in tip and f"{N / 1e3:+.1f} kN" in tip and "tension" in tip
    # the screenshot: tension red and compression blue rods, the green loads, the colour bar
    im0 = np.asarray(Image.open(first).convert("RGB")).astype(int)
    im1 = np.asarray(Image.open(last).convert("RGB")).astype(int)

    bar = 12 + v["width"] - 7 * max(11, round(min(v["width"], v["height"]) / 36))   # the colour bar's left

    def count(im, rgb, tol=40):                 # pixels of that colour left of the colour bar
        return int((np.abs(im[:, :bar] - np.array(rgb)).max(axis=2) <= tol).sum())

    def reds(im):                               # reddish / bluish pixels (any shade of the map)
        r, b = im[:, :bar, 0], im[:, :bar, 2]
        return int((r > b + 60).sum()), int((b > r + 60).sum())
    assert min(reds(im1)) > 400
    assert count(im1, (20, 140, 20), 25) > 100
    # at t = 0 (the loads just applied) the rods carry nothing yet: grey, no purple reactions;
    # the slider changed the picture
    assert count(im0, (150, 40, 170), 25) < count(im1, (150, 40, 170), 25) // 4
    assert reds(im0)[0] < reds(im1)[0] // 4 and reds(im0)[1] < reds(im1)[1] // 4
    assert v["fmax"] > 0


@needs_browser
def test_a_broken_page_says_so_in_text(tmp_path):
    page = render_page(scene_path("two_bar.yaml"), tmp_path / "two.html", "--duration", "0.2")
    text = open(page, encoding="utf-8").read()
    broken = tmp_path / "broken.html"
    broken.write_text(text.replace('"format":"fpm-frames/1"', '"format":"fpm-frames/9"'), encoding="utf-8")
    dom = browser(str(broken))
    attrs = body_attrs(dom)
    assert attrs.get("data-fpm-error") == "true" and "data-fpm-ready" not in attrs
    msg = re.search(r'<div id="fpm-error"[^>]*>(.*?)</div>', dom, re.S).group(1)
    assert "could not be shown" in msg and "fpm-frames/9" in msg


@needs_browser
def test_a_3d_page_draws_and_turns(tmp_path):
    page = render_page(scene_path("tripod.yaml"), tmp_path / "tripod.html")
    data, _ = blocks(page)
    fr = data["fpm-frames"]
    assert all(len(p[0]) == 3 for p in fr["particles"].values())
    shot = tmp_path / "tripod.png"
    dom = browser(page, "frame=last", shot=shot)
    assert body_attrs(dom).get("data-fpm-ready") == "true" and "drag to turn" in dom
    im = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    blue = (np.abs(im - np.array((31, 75, 214))).max(axis=2) <= 40).sum()
    assert blue > 200           # the legs in compression
    assert body_attrs(dom).get("data-fpm-view") == "60,20"        # the scene's camera
    # turned to another azimuth / elevation: another picture
    turned = tmp_path / "turned.png"
    dom2 = browser(page, "frame=last&azimuth=150&elevation=60", shot=turned)
    assert body_attrs(dom2).get("data-fpm-view") == "150,60"
    im2 = np.asarray(Image.open(turned).convert("RGB")).astype(int)
    assert (np.abs(im2 - im).max(axis=2) > 60).sum() > 500
    # a mouse drag on the canvas (pointer events): 0.4° a pixel, left turns the azimuth up
    dragged = tmp_path / "dragged.png"
    dom3 = browser(page, "frame=last&drag=-225,100", shot=dragged)
    assert body_attrs(dom3).get("data-fpm-view") == "150,60"
    im3 = np.asarray(Image.open(dragged).convert("RGB")).astype(int)
    assert (np.abs(im3 - im2).max(axis=2) > 60).sum() < 50          # the same view as asked for
