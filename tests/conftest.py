"""Test set-up: Taichi on the CPU with 2 threads, a fresh program for each test module (never per
test: FACTS.md)."""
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
    from engine.model.scene import load_scene
    return load_scene(scene_path(name))


def simulate(scene_or_name, model=None, **overrides):
    """Run a scene through the engine (no subprocess). Returns (model, settings, outcome)."""
    from engine.model.model import build_model
    from engine.run.runner import make_simulation, run, settings_for
    scene = load(scene_or_name) if isinstance(scene_or_name, str) else scene_or_name
    model = model or build_model(scene)
    layout = overrides.pop("layout", "auto")
    st = settings_for(scene, model, layout=layout, **overrides)
    sim = make_simulation(model, st)
    return model, st, run(sim, st, probes=scene.probes, history_every=scene.history_every)


def scaled_loads(model, factor):
    return model.with_changes(load_force=model.load_force * factor)


# Each test module's kernels are cached in a folder of its own (Taichi's offline cache): under
# $TI_OFFLINE_CACHE_FILE_PATH when it is set (an empty folder there gives a cold run), else beside
# Taichi's own cache.
KERNEL_CACHE = os.environ.get("TI_OFFLINE_CACHE_FILE_PATH") or os.path.join(
    os.path.expanduser("~"), ".cache", "taichi", "fpm-tests")


@pytest.fixture(scope="module", autouse=True)
def fresh_taichi_per_module(request):
    """Each test module runs on a fresh Taichi program with its own kernel cache folder, as its
    own process would. Taichi keys a cached kernel by IR that names fields by SNode ids, and
    those depend on every field the process allocated before: without a fresh program a module's
    kernels hit the cache only when the same modules ran before it on the same worker in the same
    order (xdist hands out files in whatever order the workers finish them, so a "warm" suite
    run recompiled most kernels). With one folder per module, written by one process at a time
    (the lock: two runs of the suite at once wait for each other module by module), no process
    reads a cache file another one is rewriting. The pool's simulations go with their program."""
    import fcntl
    import taichi
    import tools.backend as backend
    from engine.core import pool
    path = os.path.join(KERNEL_CACHE, request.module.__name__.rsplit(".", 1)[-1])
    os.makedirs(path, exist_ok=True)
    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        pool.clear()
        gc.collect()
        taichi.reset()                          # the program of the collection (or none)
        os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = path    # read by ti.init and by `fpm` subprocesses
        backend.forget()                        # tools.backend.init runs ti.init once: once more
        init("cpu", threads=2)
        yield
        pool.clear()
        gc.collect()
        taichi.reset()                          # writes this module's kernels into its folder
