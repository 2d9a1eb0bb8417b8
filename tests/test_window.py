"""The real window under Xvfb, driven by xdotool: the program's own event log and saved scenes
show each input's effect. Each test runs the window in a subprocess with a time limit, so a crash
fails that test only."""
import json
import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from tests.conftest import ROOT, scene_path

# the heavy tier (make test-heavy): each test starts Xvfb and a real `fpm view` and waits on it
pytestmark = [pytest.mark.heavy,
              pytest.mark.skipif(not (shutil.which("Xvfb") and shutil.which("xdotool")),
                                 reason="needs Xvfb and xdotool (apt-get install xvfb xdotool)")]

FPS_LINE = re.compile(r"^fpm view: (\d+) frames in ([\d.]+) s, ([\d.]+) fps \(median frame ([\d.]+) ms: "
                      r"simulation ([\d.]+) ms, drawing ([\d.]+) ms\)$")


def _lock_alive(n):
    """Whether display n's lock file names a live process (a killed Xvfb leaves its lock and
    socket behind; Xvfb itself takes over such a stale lock)."""
    try:
        pid = int(open(f"/tmp/.X{n}-lock").read().strip())
    except (OSError, ValueError):
        return os.path.exists(f"/tmp/.X{n}-lock")
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def free_display():
    for n in range(91, 140):
        if not os.path.exists(f"/tmp/.X{n}-lock") and not os.path.exists(f"/tmp/.X11-unix/X{n}"):
            return f":{n}"
    for n in range(91, 140):
        if not _lock_alive(n):
            return f":{n}"
    pytest.skip("no free X display number")


def read_log(path):
    if not os.path.exists(path):
        return []
    out = []
    for line in open(path):
        try:
            out.append(json.loads(line))
        except ValueError:
            pass
    return out


def wait_for(pred, timeout):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = pred()
        if v:
            return v
        time.sleep(0.15)
    return None


class Window:
    """One `fpm view` under its own Xvfb; `events(name)` reads the event log."""

    def __init__(self, tmp_path, args):
        from render.ggui import vulkan_available
        if not vulkan_available():
            pytest.skip("no Vulkan (apt-get install libvulkan1 mesa-vulkan-drivers)")
        self.disp = free_display()
        self.xvfb = subprocess.Popen(["Xvfb", self.disp, "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.env = dict(os.environ, DISPLAY=self.disp)
        self.log, self.shot, self.dir = tmp_path / "events.jsonl", tmp_path / "shot.png", tmp_path
        time.sleep(0.8)
        self.app = subprocess.Popen([sys.executable, "-m", "tools.cli", "view", *args, "--log", str(self.log),
                                     "--screenshot", str(self.shot)],
                                    cwd=str(tmp_path), env=dict(self.env, PYTHONPATH=ROOT),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.layout = wait_for(lambda: next((e for e in read_log(self.log) if e["event"] == "layout"), None), 90)
        assert self.layout, "the window did not start: " + (self.app.stderr.read() if self.app.poll() is not None else "")
        self.wid = subprocess.run(["xdotool", "search", "--sync", "--name", "FPM Studio"], env=self.env,
                                  capture_output=True, text=True, timeout=30).stdout.split()[0]

    def events(self, name=None):
        return [e for e in read_log(self.log) if name is None or e["event"] == name]

    def xdo(self, *args, pause=0.15):
        subprocess.run(["xdotool", *args], env=self.env, check=True, timeout=30)
        time.sleep(pause)

    def click(self, x, y, button="1"):
        """Move, let the window see the pointer there, click, and wait until the window has
        handled the click (its log has one more 'click'), so clicks never overlap."""
        n = len(self.events("click"))
        self.xdo("mousemove", "--window", self.wid, str(int(x)), str(int(y)), pause=0.3)
        self.xdo("click", button, pause=0.1)
        if button == "1":
            wait_for(lambda: len(self.events("click")) > n, 10)

    def key(self, k):
        self.xdo("key", "--window", self.wid, k)

    def wait(self, name, count=1, timeout=15, where=lambda e: True):
        return wait_for(lambda: len([e for e in self.events(name) if where(e)]) >= count, timeout)

    def close(self):
        if self.app.poll() is None:
            self.app.kill()
        self.xvfb.terminate()               # SIGTERM: Xvfb removes its lock and socket
        try:
            self.xvfb.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.xvfb.kill()


def test_build_a_triangle_by_clicks(tmp_path):
    """Empty canvas: three clicks make three particles, four particle clicks round the triangle
    make exactly three rods, a fourth click on an existing rod's pair is refused, f pins N1; the
    saved scene has 3 particles, 3 rods and one support; a drag moves a particle; clicks on the
    panel never reach the canvas; undo returns to the empty canvas; Esc writes the screenshot
    and the fps line of docs/user-guide.md is printed."""
    w = Window(tmp_path, [])
    try:
        pts = [(200, 520), (520, 520), (360, 260)]       # window pixels, far from each other
        for x, y in pts:
            w.click(x, y)
        assert w.wait("add_particle", 3)
        for x, y in pts + [pts[0]]:                       # N1 → N2 → N3 → N1
            w.click(x, y)
        assert w.wait("add_rod", 3)
        w.click(*pts[1])                                  # N1–N2 again: refused, with a message
        assert w.wait("refused", 1, where=lambda e: "already joins" in e["message"])
        w.click(*pts[1], button="3")                      # right click ends the chain
        assert w.wait("chain_end")
        w.click(*pts[0])                                  # selects N1 (and starts a chain)
        assert w.wait("select", where=lambda e: e["item"] == ["particle", "N1"])
        w.key("f")
        assert w.wait("support", where=lambda e: e["particle"] == "N1" and e["support"] == ["x", "y"])
        w.key("w")
        assert w.wait("save")
        doc = yaml.safe_load(open(tmp_path / "edited_scene.yaml"))
        assert len(doc["particles"]) == 3 and len(doc["rods"]) == 3
        pairs = {frozenset(r["nodes"]) for r in doc["rods"]}
        assert pairs == {frozenset(p) for p in (("N1", "N2"), ("N2", "N3"), ("N3", "N1"))}
        assert [p["id"] for p in doc["particles"] if p.get("support")] == ["N1"]
        # leave build mode, drag N3 to the right (paused: the drag alone moves it)
        w.key("b")
        x3, y3 = pts[2]
        w.xdo("mousemove", "--window", w.wid, str(x3), str(y3), pause=0.15)
        w.xdo("mousedown", "1")
        for k in range(1, 5):
            w.xdo("mousemove", "--window", w.wid, str(x3 + 15 * k), str(y3), pause=0.3)
        time.sleep(0.6)                                   # the window has seen the last position
        w.xdo("mouseup", "1")
        rel = wait_for(lambda: next(iter(w.events("release")), None), 15)
        assert rel and rel["particle"] == "N3"
        x_before = [p for p in doc["particles"] if p["id"] == "N3"][0]["pos"][0]
        assert rel["pos"][0] > x_before + 0.3            # metres (60 px at ~70 px/m)
        # clicks on the panel never reach the canvas
        before = len(w.events("select"))
        w.click(w.layout["panel_x"] + 150, 700)
        time.sleep(0.5)
        assert len(w.events("select")) == before
        w.key("space")
        assert w.wait("run")
        w.key("space")
        for k in range(7):                                # 3 particles + 3 rods + 1 support
            w.key("z")
            assert w.wait("undo", k + 1)
        w.key("w")
        assert w.wait("save", 2)
        doc = yaml.safe_load(open(tmp_path / "edited_scene.yaml"))
        assert doc["particles"] == [] and doc["rods"] == []
        w.key("Escape")
        out, err = w.app.communicate(timeout=60)
        assert w.app.returncode == 0, err[-2000:]
        assert os.path.exists(w.shot)                    # Esc honours --screenshot
        from PIL import Image
        assert np.asarray(Image.open(w.shot).convert("L"), float).std() > 10
        assert w.events("exit")[0]["frames"] > 5
    finally:
        w.close()


def test_lecture_scene_select_and_fps_line(tmp_path):
    """A lecture scene: a click on rod CD selects it, the window closes by itself after
    --exit-after, writes the screenshot (not blank) and prints the docs/user-guide.md fps line."""
    w = Window(tmp_path, [scene_path("hyperstatic_square.yaml"), "--exit-after", "6"])
    try:
        cd = w.layout["rods"]["CD"]
        w.click(cd[0] - 70, cd[1])                        # on CD, away from its label
        assert w.wait("select", where=lambda e: e["item"] == ["rod", "CD"])
        w.key("l")
        assert w.wait("labels", where=lambda e: e["on"] is False)
        out, err = w.app.communicate(timeout=60)
        assert w.app.returncode == 0, err[-2000:]
        m = next(filter(None, map(FPS_LINE.match, out.strip().splitlines())), None)
        assert m, out
        assert out.strip().splitlines()[-1].startswith("fpm view: status ")
        assert int(m.group(1)) > 5 and float(m.group(3)) > 0
        from PIL import Image
        im = np.asarray(Image.open(w.shot).convert("RGB"), float)
        assert im.std() > 20
        # the selection is drawn in the highlight colour (cyan), which no legend entry uses
        cyan = (np.abs(im - np.array([0, 190, 215])).sum(axis=2) < 40).sum()
        assert cyan > 50
    finally:
        w.close()


def test_build_beams_by_clicks_on_a_truss_and_clamp_with_f(tmp_path):
    """t then two clicks draw a beam from B of the hyperstatic square to a new joint (the truss
    becomes a frame whose check finds a mechanism: the beam turns about B; drawing its arrows
    closed the window once), a click on C closes it into a stiff corner, f twice clamps the new
    joint (rz), w saves a frame, Esc ends the chain then closes, the screenshot is drawn."""
    w = Window(tmp_path, [scene_path("hyperstatic_square.yaml")])
    try:
        P = w.layout["particles"]
        B, C = P["B"], P["C"]
        w.key("b")
        w.key("t")
        assert w.wait("next_member", where=lambda e: e["member"] == "beam")
        new = (B[0] + 110, (B[1] + C[1]) / 2)
        w.click(*B)
        w.click(*new)                                     # N5, joined to B by a beam
        assert w.wait("add_rod", where=lambda e: e["kind"] == "beam" and e["nodes"][0] == "B")
        time.sleep(1.0)                                   # frames drawn with the mechanism's arrows
        assert w.app.poll() is None, w.app.stderr.read()[-2000:]
        w.click(*C)
        assert w.wait("add_rod", 2)
        w.click(*C, button="3")
        w.click(*new)                                     # selects N5 (and starts a chain from it)
        w.key("f")
        w.key("f")
        assert w.wait("support", where=lambda e: e["particle"] == "N5" and e["support"] == ["x", "y", "rz"])
        w.key("w")
        assert w.wait("save")
        doc = yaml.safe_load(open(tmp_path / "edited_scene.yaml"))
        beams = [r for r in doc["rods"] if r.get("type") == "beam"]
        assert len(beams) == 2 and all(r["EI"] > 0 for r in beams)
        assert [p["support"] for p in doc["particles"] if p["id"] == "N5"] == [["x", "y", "rz"]]
        w.key("Escape")                                   # ends the chain from N5
        w.key("Escape")
        out, err = w.app.communicate(timeout=60)
        assert w.app.returncode == 0, err[-2000:]
        from PIL import Image
        assert np.asarray(Image.open(w.shot).convert("L"), float).std() > 10
    finally:
        w.close()


@pytest.mark.parametrize("case", ["equilibrium", "collapsed", "diverged"])
def test_view_run_ends_with_fpm_runs_status_and_time(tmp_path, case):
    """`fpm view SCENE --run` prints on closing the status and time `fpm run` reports for the
    scene: a run to equilibrium, a collapse (2.04 s of simulated time) and a divergence."""
    from engine.model.model import build_model
    from engine.run.runner import make_simulation, run, settings_for
    from engine.model.scene import load_scene
    from tests.test_one_verdict import CASES
    path = tmp_path / f"{case}.yaml"
    path.write_text(yaml.safe_dump(CASES[case]()))
    scene = load_scene(str(path))
    model = build_model(scene)
    st = settings_for(scene, model)
    out = run(make_simulation(model, st), st)
    assert out.status == case
    w = Window(tmp_path, [str(path), "--run", "--exit-after", "30"])
    try:
        text, err = w.app.communicate(timeout=120)
        assert w.app.returncode == 0, err[-2000:]
        assert text.strip().splitlines()[-1] == f"fpm view: status {out.status} at t = {out.time:.6g} s", text
    finally:
        w.close()
