"""`pip install .` (not editable) gives a working `fpm` outside the checkout, shipped scenes
included (docs/architecture.md, "Packaging"); the lock pins every package the venv holds."""
import os
import shutil
import subprocess
import sys
import tomllib

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def pyproject():
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        return tomllib.load(f)


def test_every_package_folder_is_listed():
    """A sub-package left out of pyproject's list is missing from a wheel (and only from a wheel:
    the editable install and the checkout still find it)."""
    listed = set(pyproject()["tool"]["setuptools"]["packages"])
    found = set()
    for top in ("engine", "render", "tools"):
        for here, dirs, files in os.walk(os.path.join(ROOT, top)):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            if "__init__.py" in files:
                found.add(os.path.relpath(here, ROOT).replace(os.sep, "."))
    assert found <= listed, f"not in pyproject.toml's packages: {sorted(found - listed)}"
    assert pyproject()["tool"]["setuptools"]["package-dir"] == {"fpm_scenes": "scenes"}


def test_the_lock_pins_every_dependency():
    """Every requirement of the project (and of its test extra) has an exact version in the lock."""
    lock = {}
    for line in open(os.path.join(ROOT, "tools", "constraints.txt")):
        line = line.strip()
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"tools/constraints.txt: '{line}' is not pinned with =="
            lock[name.lower().replace("_", "-")] = version
    proj = pyproject()["project"]
    reqs = proj["dependencies"] + proj["optional-dependencies"]["test"]
    for req in reqs:
        name = req.split(";")[0]
        for c in "<>=!~[ ":
            name = name.split(c)[0]
        assert name.lower().replace("_", "-") in lock, f"{req} has no exact version in the lock"


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git to list the tracked files")
def test_a_plain_install_runs_a_shipped_scene_by_name(tmp_path):
    """Install the tracked files (not editable) into a folder and run `fpm` from elsewhere:
    the code comes from the install, the scene from its packaged copy (`fpm run two_bar`)."""
    src = tmp_path / "src"
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in files.decode().split("\0"):
        if rel and os.path.exists(os.path.join(ROOT, rel)):
            os.makedirs(src / os.path.dirname(rel), exist_ok=True)
            shutil.copy2(os.path.join(ROOT, rel), src / rel)
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--target", str(site), str(src)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert (site / "fpm_scenes" / "two_bar.yaml").is_file()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site))
    code = ("import engine, tools.shipped as s; print(engine.__file__); print(s.scene_dir());"
            "from tools.cli import main; raise SystemExit(main(['check', 'two_bar', '-o', 'c.json']))")
    p = subprocess.run([sys.executable, "-P", "-c", code], cwd=elsewhere, env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    engine_file, scenes = p.stdout.split()[:2]
    assert engine_file.startswith(str(site)) and scenes.startswith(str(site))
    assert '"stable": true' in (elsewhere / "c.json").read_text()
    p = subprocess.run([sys.executable, "-P", "-c", "from tools.cli import main; raise SystemExit(main(['scenes']))"],
                       cwd=elsewhere, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "hyperstatic_square" in p.stdout and "hard/von_mises_arch" in p.stdout
