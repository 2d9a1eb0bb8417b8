"""Test set-up: Taichi initialised once per process on the CPU (FACTS.md: never per test)."""
import gc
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


@pytest.fixture(scope="module", autouse=True)
def fresh_taichi_per_module():
    """Each test module starts on a fresh Taichi program, as its own process would. Taichi's offline
    kernel cache keys a kernel by its IR, which names fields by the ids of their SNodes: ids
    that depend on every field the process allocated before. Without this, a module's kernels
    hit the cache only when the same modules ran before it on the same worker in the same order,
    and xdist hands files to its two workers in whatever order they finish (a "warm" suite run
    recompiled most of its kernels; a module run alone never reused the suite's). The pool's
    simulations go with the program they were compiled in."""
    from engine import pool
    import tools.backend as backend
    pool.clear()
    gc.collect()
    _end_program()
    backend._ARCH = None          # tools.backend.init runs ti.init once per process: once more
    init("cpu", threads=2)
    yield


def _end_program():
    """Taichi writes its offline kernel cache as a program ends (`ti.reset()`, process exit) and
    skips it (a warning, the kernels lost) when another process holds the cache's lock: the two
    xdist workers end modules and the session at the same moments. Write it one process at a time."""
    import fcntl
    import taichi
    cfg = taichi.lang.impl.current_cfg()
    if not cfg.offline_cache:
        taichi.reset()
        return
    with open(cfg.offline_cache_file_path.rstrip("/") + ".fpm-tests.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        taichi.reset()


def pytest_sessionfinish(session):
    _end_program()
