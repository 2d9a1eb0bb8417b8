"""Robust on every input: bad or hostile scenes, arrays and command lines end with exit 2
and one line naming the file and the place; no crash, hang, runaway memory or half-written file."""
import json
import os
import re
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from engine.model import limits
from engine.model.scene import SceneError, load_scene
from tests.conftest import ROOT, scene_path
from tools import cli

BASE = """format: fpm-scene/1
simulation: {duration: 0.002, dt: 1.0e-4}
particles:
  - {id: A, pos: [0, 0], support: [x, y]}
  - {id: B, pos: [1, 0], mass: 1.0}
rods:
  - {id: AB, nodes: [A, B], EA: 1.0e6}
loads:
  - {node: B, force: [10, 0]}
"""


def scene_file(tmp_path, text=BASE, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def refused(capsys, argv, *words):
    """Run `fpm argv` in-process: exit 2, one line on stderr containing every word."""
    code = cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


# -- YAML 1.2 semantics ------------------------------------------------------------------------------
def test_yaml12_accepts_what_yaml11_refused(tmp_path):
    """`every: 1e3` is the integer 1000 and an id `on` is text (both YAML 1.2); `1.0e3` too."""
    text = BASE.replace("id: A,", "id: on,").replace("[A, B]", "[on, B]") + "history: {every: 1e3}\n"
    sc = load_scene(scene_file(tmp_path, text))
    assert sc.particle_ids == ["on", "B"] and sc.history_every == 1000
    sc = load_scene(scene_file(tmp_path, BASE.replace("id: B,", "id: yes,").replace("[A, B]", "[A, yes]")
                               .replace("node: B", "node: yes") + "history: {every: 1.0e3}\n"))
    assert sc.particle_ids == ["A", "yes"] and sc.history_every == 1000


@pytest.mark.parametrize("change, place, word", [
    (("EA: 1.0e6", "EA: 1.0e6, mass_per_length: 1:30"), "rods[0].mass_per_length", "'1:30'"),  # not 90
    (("mass: 1.0}", "mass: 1.0, support: 1}"), "particles[1].support", "list"),                # not a pin
    (("mass: 1.0}", "mass: 1.0, support: yes}"), "particles[1].support", "'yes'"),
    (("history", "history"), "history.every", "whole number"),
])
def test_yaml11_surprises_refused(tmp_path, change, place, word):
    text = BASE.replace(*change) + ("history: {every: 2.5}\n" if change[0] == "history" else "")
    with pytest.raises(SceneError) as e:
        load_scene(scene_file(tmp_path, text))
    assert f"s.yaml: {place}:" in str(e.value) and word in str(e.value)


def test_alias_bomb_refused_before_expanding(tmp_path, capsys):
    """Nine aliases of nine aliases ... nine levels deep: 9^9 = 387 M values if expanded."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, 10):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    text = "\n".join(lines) + "\n" + BASE + "view:\n  title: *a9\n"
    t0 = time.perf_counter()
    refused(capsys, ["render", scene_file(tmp_path, text), "-o", str(tmp_path / "a.gif")], "s.yaml", "expands")
    assert time.perf_counter() - t0 < 2.0
    assert not (tmp_path / "a.gif").exists()


def test_recursive_alias_and_deep_nesting(tmp_path, capsys):
    refused(capsys, ["run", scene_file(tmp_path, "format: fpm-scene/1\nview: &v {title: *v}\n")], "s.yaml")
    deep = BASE + "view: {title: " + "[" * 5000 + "]" * 5000 + "}\n"
    refused(capsys, ["run", scene_file(tmp_path, deep)], "s.yaml", "line")


def test_huge_scene_refused_at_once(tmp_path, capsys):
    p = tmp_path / "big.yaml"
    with open(p, "w") as fh:                        # 50 MB: refused from its size, not parsed
        fh.write(BASE)
        fh.seek(50 * 2 ** 20)
        fh.write("# end\n")
    t0 = time.perf_counter()
    refused(capsys, ["run", str(p)], "big.yaml", "50.0 MB", "FPM_MAX_SCENE_MB")
    assert time.perf_counter() - t0 < 1.0


# -- view.* and command-line numbers -----------------------------------------------------------------
@pytest.mark.parametrize("view, word", [
    ("{size: big}", "view.size"), ("{size: 20000x20000}", "view.size"), ("{fps: 0}", "view.fps"),
    ("{frames: 1}", "view.frames"), ("{frames: 100000}", "view.frames"), ("{scale: .inf}", "view.scale"),
    ("{frames: 2000, size: 8000x8000}", "frame pixels"), ("{title: [1, 2]}", "view.title"),
    ("{labels: maybe}", "view.labels"),
])
def test_view_hints_validated_for_every_command(tmp_path, capsys, view, word):
    path = scene_file(tmp_path, BASE + f"view: {view}\n")
    refused(capsys, ["run", path], "s.yaml", word)          # run reads view too: one layer for all
    refused(capsys, ["render", path, "-o", str(tmp_path / "a.gif")], "s.yaml", word)
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.parametrize("argv, word", [
    (["run", "{s}", "--dt", "inf"], "--dt"), (["run", "{s}", "--dt", "nan"], "--dt"),
    (["run", "{s}", "--duration", "inf"], "--duration"), (["run", "{s}", "--duration", "-1"], "--duration"),
    (["run", "{s}", "--dt", "1e-300"], "steps"), (["run", "{s}", "--duration", "1e308"], "steps"),
    (["run", "{s}", "--max-steps", "0"], "--max-steps"), (["run", "{s}", "--max-steps", "many"], "--max-steps"),
    (["render", "{s}", "-o", "{d}/a.gif", "--fps", "0"], "--fps"),
    (["render", "{s}", "-o", "{d}/a.gif", "--frames", "1"], "--frames"),
    (["render", "{s}", "-o", "{d}/a.gif", "--size", "big"], "--size"),
    (["render", "{s}", "-o", "{d}/a.gif", "--size", "20000x20000"], "--size"),
    (["render", "{s}", "-o", "{d}/a.gif", "--scale", "inf"], "--scale"),
    (["view", "{s}", "--exit-after", "nan"], "--exit-after"),
])
def test_command_line_numbers(tmp_path, capsys, argv, word):
    s = scene_file(tmp_path)
    argv = [a.format(s=s, d=tmp_path) for a in argv]
    refused(capsys, argv, word)
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]


# -- non-finite intermediates ----------------------------------------------------------------------
@pytest.mark.parametrize("change, place", [
    (("[1, 0], mass", "[0, 0], mass"), "rods[0].nodes"),                 # both ends at one point …
    (("[1, 0], mass", "[1.0e308, 0], mass"), "particles[1].pos"),
    (("[1, 0], mass", "[1.0e11, 1.0e11], mass"), "rods[0]"),             # strain energy overflows
    (("mass: 1.0}", "mass: 1.0, vel: [1.0e200, 0]}"), "particles[1]"),   # kinetic energy overflows
])
def test_nonfinite_starts_named_before_the_run(tmp_path, capsys, change, place):
    text = BASE.replace(*change).replace("EA: 1.0e6", "EA: 1.0e300, rest_length: 1.0"
                                         if "1.0e11" in change[1] else "EA: 1.0e6, rest_length: 1.0")
    out = tmp_path / "r.json"
    refused(capsys, ["run", scene_file(tmp_path, text), "-o", str(out)], "s.yaml", place)
    assert not out.exists()


def test_run_length_guard_and_max_steps(tmp_path, capsys):
    """EA 1e308 with dt: auto gives dt ≈ 1e-154 s: refused (naming dt, duration and the steps)
    before anything runs; --max-steps lowers or raises the bound."""
    ea = scene_file(tmp_path, BASE.replace("dt: 1.0e-4", "dt: auto").replace("EA: 1.0e6", "EA: 1.0e308"), "ea.yaml")
    t0 = time.perf_counter()
    err = refused(capsys, ["run", ea], "ea.yaml", "dt = ", "duration = 0.002 s", "steps", "--max-steps")
    assert time.perf_counter() - t0 < 2.0 and re.search(r"take \d(\.\d+)?e\+\d{3} steps", err)
    s = scene_file(tmp_path)        # 20 steps
    refused(capsys, ["run", s, "--max-steps", "10"], "20 steps", "10 allowed")
    refused(capsys, ["render", s, "-o", str(tmp_path / "a.gif"), "--max-steps", "10"], "20 steps")
    assert cli.main(["run", s, "--max-steps", "1e3", "-o", str(tmp_path / "r.json")]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["steps"] == 20
    assert limits.run_steps(1e-154, 0.002) > 1e150 and limits.run_steps(1e-300, 1e308) == float("inf")


# -- arrays (.npz) ------------------------------------------------------------------------------------
ARR = """format: fpm-scene/1
arrays: {name}
materials: {{a: {{EA: 1.0e6, mass_per_length: 1.0}}, b: {{EA: 2.0e6, mass_per_length: 1.0}}}}
"""
GOOD = {"particle_pos": np.array([[0, 0], [1, 0], [1, 1.0]]),
        "particle_support": np.array([[1, 1], [0, 1], [0, 0]], bool),
        "rod_nodes": np.array([[0, 1], [1, 2], [0, 2]]), "rod_material": np.array([0, 0, 1])}


def npz_scene(tmp_path, name="m.npz", **arrays):
    if arrays:
        np.savez(tmp_path / name, **{**GOOD, **arrays})
    return scene_file(tmp_path, ARR.format(name=name))


def arrays_error(path):
    with pytest.raises(SceneError) as e:
        load_scene(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("s.yaml: arrays")
    return msg


def test_arrays_must_lie_in_the_scene_folder(tmp_path):
    sub = tmp_path / "scene"
    sub.mkdir()
    np.savez(tmp_path / "outside.npz", **GOOD)
    for name in ("../outside.npz", str(tmp_path / "outside.npz"), "sub/../../outside.npz"):
        assert "folder" in arrays_error(scene_file(sub, ARR.format(name=name)))


def test_arrays_dtypes(tmp_path):
    assert "complex" in arrays_error(npz_scene(tmp_path, particle_pos=GOOD["particle_pos"] + 1j))
    assert "particle_support" in arrays_error(npz_scene(tmp_path, particle_support=np.array([["x", "y"]] * 3)))
    assert "rod_material[1]" in arrays_error(npz_scene(tmp_path, rod_material=np.array([0, 0.5, 1])))
    sc = load_scene(npz_scene(tmp_path, rod_material=np.array([0.0, 0.0, 1.0])))   # integral floats: fine
    assert list(sc.rod_EA) == [1e6, 1e6, 2e6]
    np.savez(tmp_path / "o.npz", particle_pos=np.array([[0, 0], None], dtype=object))   # pickled
    assert "object" in arrays_error(scene_file(tmp_path, ARR.format(name="o.npz")))


def test_arrays_broken_files_named(tmp_path):
    np.save(tmp_path / "plain.npy", GOOD["particle_pos"])
    os.replace(tmp_path / "plain.npy", tmp_path / "plain.npz")
    assert "plain.npz" in arrays_error(scene_file(tmp_path, ARR.format(name="plain.npz")))
    np.savez(tmp_path / "t.npz", **GOOD)
    data = (tmp_path / "t.npz").read_bytes()
    (tmp_path / "t.npz").write_bytes(data[: len(data) // 2])
    assert "t.npz" in arrays_error(scene_file(tmp_path, ARR.format(name="t.npz")))
    with zipfile.ZipFile(tmp_path / "n.npz", "w") as z:      # a member that is no npy
        z.writestr("particle_pos.npy", b"hello")
    assert "particle_pos" in arrays_error(scene_file(tmp_path, ARR.format(name="n.npz")))


MEMORY_CHILD = r"""
import os, resource, sys, json, zipfile, zlib
resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))       # 1 GiB of address space
sys.path.insert(0, sys.argv[1])
import numpy as np
from engine.model.scene import SceneError, load_scene
d = sys.argv[2]
# a zip bomb: a 2 GiB array of zeros deflated to ~9 MB (one compressed 16 MiB block repeated,
# so the test does not spend seconds compressing 2 GiB)
BLOCK = 1 << 24
co = zlib.compressobj(1, zlib.DEFLATED, -15)
B = co.compress(bytes(BLOCK)) + co.flush(zlib.Z_FULL_FLUSH)

class Bomb:
    def __init__(self):
        self.real = zlib.compressobj(1, zlib.DEFLATED, -15)
    def compress(self, data):
        return B if len(data) == BLOCK else self.real.compress(data) + self.real.flush(zlib.Z_FULL_FLUSH)
    def flush(self):
        return self.real.flush()

zipfile._get_compressor = lambda *a: Bomb()
zipfile.crc32 = lambda data, crc=0: 0
zero = bytes(BLOCK)
with zipfile.ZipFile(os.path.join(d, "bomb.npz"), "w", zipfile.ZIP_DEFLATED) as z:
    with z.open("particle_pos.npy", "w", force_zip64=True) as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False,
                                                   "shape": ((1 << 30) // 8, 2)})
        for _ in range((2 << 30) // BLOCK):
            fh.write(zero)
out = {"size": os.path.getsize(os.path.join(d, "bomb.npz"))}
for name in ("bomb.yaml", "alias.yaml"):
    try:
        load_scene(os.path.join(d, name))
        out[name] = "accepted"
    except SceneError as e:
        out[name] = str(e)
print(json.dumps(out))
"""


def test_memory_bombs_under_a_memory_limit(tmp_path):
    """Under a 1 GiB address-space limit: the 2 GiB zip bomb and a YAML alias bomb are refused
    from their headers / node graph, within seconds."""
    (tmp_path / "bomb.yaml").write_text(ARR.format(name="bomb.npz"))
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 10)]
    (tmp_path / "alias.yaml").write_text("\n".join(lines) + "\nformat: fpm-scene/1\n")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", MEMORY_CHILD, ROOT, str(tmp_path)], capture_output=True,
                       text=True, timeout=60, env=env)
    assert p.returncode == 0, p.stderr[-500:]
    out = json.loads(p.stdout)
    assert out["size"] < 16 * 2 ** 20
    assert "bomb.yaml: arrays.particle_pos:" in out["bomb.yaml"] and "2 GiB" in out["bomb.yaml"]
    assert "alias.yaml:" in out["alias.yaml"] and "expands" in out["alias.yaml"]


# -- output paths, atomic writes, interrupts ----------------------------------------------------------
def test_output_paths_checked_before_any_work(tmp_path, capsys):
    s = scene_path("hyperstatic_square.yaml")
    for argv in (["run", s, "-o", "nodir/r.json"], ["run", s, "--history", "nodir/h.csv"],
                 ["render", s, "-o", "nodir/a.gif"], ["render", s, "-o", str(tmp_path / "a.gif"),
                                                      "--frames-dir", "nodir/frames"],
                 ["force-method", s, "--redundant", "rod:CD", "--png", "nodir/p.png"]):
        t0 = time.perf_counter()
        err = refused(capsys, argv, "nodir", "does not exist")
        assert time.perf_counter() - t0 < 1.0 and ".fpm-" not in err and ".tmp" not in err
    refused(capsys, ["run", s, "-o", str(tmp_path)], "is a folder")
    assert os.listdir(tmp_path) == []


def test_atomic_write_cleans_up(tmp_path):
    from engine.run.result import atomic_path, temp_paths, write_atomic
    target = tmp_path / "r.json"
    (tmp_path / ".fpm-999999999-old.json-x.tmp").write_text("")   # left by a killed process
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(str(target)) as tmp:
            open(tmp, "w").write("half")
            raise KeyboardInterrupt
    assert os.listdir(tmp_path) == [] and not temp_paths()
    write_atomic(str(target), "{}\n")
    assert os.listdir(tmp_path) == ["r.json"] and target.read_text() == "{}\n"


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_render_leaves_nothing(tmp_path, capsys, monkeypatch, sig, code):
    """A signal at the third frame: exit 130/143, no temp file or folder, no partial frames, and
    the frames of an earlier run were removed (said on stderr) while the user's other files stay."""
    from render import writer
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(5):
        (frames / f"frame_{k:04d}.png").write_bytes(b"old")
    (frames / "notes.txt").write_text("mine")
    added = []
    real_add = writer.PngWriter.add

    def add(self, image):
        real_add(self, image)
        added.append(1)
        if len(added) == 3:
            os.kill(os.getpid(), sig)
            time.sleep(0.5)             # the handler runs here, within the frame
    monkeypatch.setattr(writer.PngWriter, "add", add)
    s = scene_file(tmp_path, BASE.replace("duration: 0.002", "duration: 0.01"))
    assert cli.main(["render", s, "-o", str(tmp_path / "a.gif"), "--frames-dir", str(frames),
                     "--frames", "8", "--size", "200x150"]) == code
    err = capsys.readouterr().err
    assert "removed 5 frames of an earlier run" in err
    assert sorted(os.listdir(tmp_path)) == ["frames", "s.yaml"]
    assert os.listdir(frames) == ["notes.txt"]


def test_frames_dir_replaces_an_earlier_run(tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(12):
        (frames / f"frame_{k:04d}.png").write_bytes(b"old")
    s = scene_file(tmp_path)
    assert cli.main(["render", s, "--frames-dir", str(frames), "--frames", "4", "--size", "160x120"]) == 0
    assert "removed 12 frames" in capsys.readouterr().err
    names = sorted(os.listdir(frames))
    assert names == [f"frame_{k:04d}.png" for k in range(len(names))] and 2 <= len(names) <= 4
    assert all((frames / n).read_bytes()[:4] == b"\x89PNG" for n in names)
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".fpm-")]


# -- property: mutated scenes RUN (not only parse) ------------------------------------------------
import glob  # noqa: E402

import yaml  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SMALL = sorted(p for p in glob.glob(os.path.join(ROOT, "scenes", "*.yaml")) if "disc_box" not in p)
EXTREME = st.one_of(st.sampled_from([0, -1, 2, 0.5, 1e-300, 1e-9, 1e9, 1e300, 1.0e308, "1:30", "on", "1e3",
                                     [], None, True, "x", [0, 0], [1e200, 1], [0.0, -1e-12]]),
                    st.floats(allow_nan=True, allow_infinity=True))


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:6]):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated_scene(draw):
    doc = yaml.safe_load(open(draw(st.sampled_from(SMALL))))
    for _ in range(draw(st.integers(1, 2))):
        target = draw(st.sampled_from([p for p in _paths(doc) if p]))
        parent = doc
        for k in target[:-1]:
            parent = parent[k]
        parent[target[-1]] = draw(EXTREME)
    return doc


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                HealthCheck.function_scoped_fixture])
@given(mutated_scene())
def test_mutated_scenes_run_cleanly(tmp_path_factory, doc):
    """A few steps of each mutated scene: exit 0, 2 or 3, never a traceback, and no NaN or
    Infinity in any file written."""
    import contextlib
    import io
    d = tmp_path_factory.mktemp("m")
    path = d / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["run", str(path), "-o", str(d / "r.json"), "--history", str(d / "h.csv"),
                         "--duration", "2e-3", "--max-steps", "20000"])
    assert code in (0, 2, 3), err.getvalue()
    assert "Traceback" not in err.getvalue()
    if code == 2:
        assert len(err.getvalue().strip().splitlines()) == 1 and not os.path.exists(d / "r.json")
    for name in os.listdir(d):
        if name != "s.yaml":
            text = (d / name).read_text()
            assert "NaN" not in text and "Infinity" not in text and "nan" not in text.lower().split(",")
            assert not name.startswith(".fpm-")


def test_force_method_with_overflowing_stiffness(capsys):
    """EA 1e308 on the hyperstatic square: sqrt(EA/L0 · m) overflows (the force method's damping,
    the stable step): refused by place before any stage runs, not a wrong 'diverged'."""
    import yaml as _yaml
    from engine.model.scene import parse_scene
    doc = _yaml.safe_load(open(scene_path("hyperstatic_square.yaml")))
    doc["materials"]["steel"]["EA"] = 1.0e308
    with pytest.raises(SceneError, match=r"x\.yaml: rods\[0\]\.EA: EA/L0 times"):
        parse_scene(doc, "x.yaml")


def test_a_scene_without_particles_is_refused_by_every_command(tmp_path, capsys):
    # `particles: []` ran to "completed" and crashed render and check --png (exit 1, ValueError)
    s = scene_file(tmp_path, "format: fpm-scene/1\nname: Empty\nparticles: []\n", "empty.yaml")
    for argv in (["run", s], ["render", s, "-o", str(tmp_path / "e.gif")],
                 ["check", s, "--png", str(tmp_path / "e.png")],
                 ["influence", s, "--rod", "a", "--path", "a,b"],
                 ["force-method", s, "--redundant", "rod:a"]):
        refused(capsys, argv, "empty.yaml", "particles", "no particles")
    assert sorted(os.listdir(tmp_path)) == ["empty.yaml"]


def test_an_output_never_overwrites_the_scene_or_another_output(tmp_path, capsys):
    # `fpm check s.yaml -o s.yaml` replaced the student's scene with the check file
    s = scene_file(tmp_path)
    text = open(s).read()
    for argv in (["run", s, "-o", s], ["check", s, "-o", os.path.join(tmp_path, ".", "s.yaml")],
                 ["influence", s, "--rod", "AB", "--path", "A,B", "-o", s]):
        refused(capsys, argv, "is the scene file")
    refused(capsys, ["run", s, "-o", str(tmp_path / "r.json"), "--history", str(tmp_path / "r.json")],
            "--history", "also given to -o")
    assert open(s).read() == text and sorted(os.listdir(tmp_path)) == ["s.yaml"]


def test_a_load_beyond_1e154_newtons_scales_to_inf_without_a_numpy_warning():
    """|F|² overflows past 1e154 N: the load scale is inf (the energy floor then treats it as
    no scale), with no RuntimeWarning printed to the user."""
    import warnings
    import yaml
    from engine.model.model import build_model
    from engine.model.scene import parse_scene
    doc = yaml.safe_load("""
format: fpm-scene/1
name: huge load
particles:
  - {id: A, pos: [0, 0], support: [x, y]}
  - {id: B, pos: [1, 0], mass: 1}
rods:
  - {id: AB, nodes: [A, B], EA: 1.0e7}
loads:
  - {node: B, force: [1.0e300, 1.0e300]}
""")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = build_model(parse_scene(doc, "huge.yaml"))
        assert model.load_scale() == float("inf")
