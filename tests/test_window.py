"""The real window under Xvfb, driven by xdotool: click a rod, press keys, drag a node; the
program's own event log shows each input's effect; the screenshot is not blank. Runs in a
subprocess with a time limit, so a crash fails this test only."""
import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.conftest import ROOT, scene_path

pytestmark = pytest.mark.skipif(not (shutil.which("Xvfb") and shutil.which("xdotool")),
                                reason="needs Xvfb and xdotool (apt-get install xvfb xdotool)")


def free_display():
    for n in range(91, 140):
        if not os.path.exists(f"/tmp/.X{n}-lock") and not os.path.exists(f"/tmp/.X11-unix/X{n}"):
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
        time.sleep(0.2)
    return None


def test_window_takes_clicks_keys_and_drags(tmp_path):
    from render.ggui import vulkan_available
    if not vulkan_available():
        pytest.skip("no Vulkan (apt-get install libvulkan1 mesa-vulkan-drivers)")
    disp = free_display()
    xvfb = subprocess.Popen(["Xvfb", disp, "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    env = dict(os.environ, DISPLAY=disp)
    log, shot = tmp_path / "events.jsonl", tmp_path / "shot.png"
    try:
        time.sleep(1.0)
        app = subprocess.Popen([sys.executable, "-m", "tools.cli", "view", scene_path("hyperstatic_square.yaml"),
                                "--log", str(log), "--exit-after", "25", "--screenshot", str(shot)],
                               cwd=str(tmp_path), env=dict(env, PYTHONPATH=ROOT),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        layout = wait_for(lambda: next((e for e in read_log(log) if e["event"] == "layout"), None), 90)
        assert layout, "the window did not start: " + (app.stderr.read() if app.poll() is not None else "")
        wid = subprocess.run(["xdotool", "search", "--sync", "--name", "FPM Studio"], env=env,
                             capture_output=True, text=True, timeout=30).stdout.split()[0]

        def xdo(*args):
            subprocess.run(["xdotool", *args], env=env, check=True, timeout=30)
            time.sleep(0.6)

        cd = layout["rods"]["CD"]
        # a point on CD away from its label box
        x, y = int(cd[0] - 70), int(cd[1])
        xdo("mousemove", "--window", wid, str(x), str(y), "click", "1")
        assert wait_for(lambda: any(e["event"] == "select" and e["item"] == ["rod", "CD"] for e in read_log(log)), 15)
        xdo("key", "--window", wid, "space")
        assert wait_for(lambda: any(e["event"] == "run" for e in read_log(log)), 15)
        xdo("key", "--window", wid, "Up")
        assert wait_for(lambda: any(e["event"] == "load_factor" for e in read_log(log)), 15)
        bx, by = (int(v) for v in layout["particles"]["B"])
        xdo("mousemove", "--window", wid, str(bx), str(by))
        xdo("mousedown", "1")
        for k in range(1, 6):
            xdo("mousemove", "--window", wid, str(bx + 12 * k), str(by - 6 * k))
        xdo("mouseup", "1")
        rel = wait_for(lambda: next((e for e in read_log(log) if e["event"] == "release"), None), 15)
        assert rel and rel["particle"] == "B"
        assert rel["pos"][0] > 1.5                  # B was dragged to the right (metres)
        xdo("key", "--window", wid, "l")
        assert wait_for(lambda: any(e["event"] == "labels" and e["on"] is False for e in read_log(log)), 15)
        # clicks on the panel never reach the canvas
        before = len([e for e in read_log(log) if e["event"] == "select"])
        px = int(layout["panel_x"] + 150)
        xdo("mousemove", "--window", wid, str(px), "700", "click", "1")
        time.sleep(1.0)
        assert len([e for e in read_log(log) if e["event"] == "select"]) == before
        out, err = app.communicate(timeout=120)
        assert app.returncode == 0, err[-2000:]
        ev = read_log(log)
        end = [e for e in ev if e["event"] == "exit"][0]
        assert end["t"] > 0 and end["frames"] > 20    # it ran: simulated time advanced
        from PIL import Image
        im = np.asarray(Image.open(shot).convert("L"), float)
        assert im.std() > 20                          # not blank
    finally:
        if "app" in locals() and app.poll() is None:
            app.kill()
        xvfb.kill()
