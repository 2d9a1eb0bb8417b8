"""Test set-up: Taichi initialised once per process on the CPU (FACTS.md: never per test)."""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
SCENES = os.path.join(ROOT, "scenes")
SHARED = os.path.join(os.path.dirname(ROOT), "shared")

from tools.backend import init  # noqa: E402

# The design card's test machine has 2 CPU cores: pin Taichi to 2 threads here, in one place, and
# pass the same cap to every `fpm` subprocess a test starts (tools/backend.py reads it).
os.environ["FPM_CPU_THREADS"] = "2"
init("cpu", threads=2)


def scene_path(name):
    return os.path.join(SCENES, name)


@pytest.fixture(scope="session")
def ti():
    import taichi
    return taichi


def load(name):
    from engine.scene import load_scene
    return load_scene(scene_path(name))


def simulate(scene_or_name, model=None, **overrides):
    """Run a scene through the engine (no subprocess). Returns (model, settings, outcome)."""
    from engine.model import build_model
    from engine.runner import make_simulation, run, settings_for
    scene = load(scene_or_name) if isinstance(scene_or_name, str) else scene_or_name
    model = model or build_model(scene)
    layout = overrides.pop("layout", "auto")
    st = settings_for(scene, model, layout=layout, **overrides)
    sim = make_simulation(model, st)
    return model, st, run(sim, st, probes=scene.probes, history_every=scene.history_every)


def scaled_loads(model, factor):
    return model.with_changes(load_force=model.load_force * factor)


def pytest_sessionfinish(session):
    """Taichi writes its offline kernel cache as the process ends, and skips it (a warning, the
    kernels lost) when another process holds the cache's lock: the two xdist workers end
    together, and each run lost one worker's kernels. Write it here, one process at a time."""
    import fcntl
    import taichi
    cfg = taichi.lang.impl.current_cfg()
    if not cfg.offline_cache:
        return
    with open(cfg.offline_cache_file_path.rstrip("/") + ".fpm-tests.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        taichi.reset()
