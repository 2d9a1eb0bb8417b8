"""What `fpm bench` and its space-lattice table (tools/bench3d.py) share: the 2D bench lattice
and the timing of a block of steps."""
import os
import time

import numpy as np



def lattice_scene(folder, stem, arrays, name, loads, fy, damping, extra=""):
    """Write arrays as STEM.npz and a scene STEM.yaml around them (the bench lattices' material:
    EA 1e7 N, yield ±fy, the damping, 1 kg/m; `loads` as (node, force) pairs), then load it
    through the scene loader: (scene, model, seconds to load)."""
    from engine.model.model import build_model
    from engine.model.scene import load_scene
    np.savez(os.path.join(folder, f"{stem}.npz"), **arrays)
    lines = "\n".join(f"  - {{node: p{k}, force: [{', '.join(repr(float(c)) for c in f)}]}}" for k, f in loads)
    with open(os.path.join(folder, f"{stem}.yaml"), "w") as fh:
        fh.write(f"""format: fpm-scene/1
name: {name}
{extra}arrays: {stem}.npz
materials:
  m: {{EA: 1.0e7, yield_tension: {fy!r}, yield_compression: {fy!r}, damping: {damping!r}, mass_per_length: 1.0}}
loads:
{lines}
""")
    t0 = time.perf_counter()
    scene = load_scene(os.path.join(folder, f"{stem}.yaml"))
    model = build_model(scene)
    return scene, model, time.perf_counter() - t0


def lattice_model(nx, ny, folder, load=1.0, fy=2.0e3, damping=50.0):
    """A braced lattice scene written as .npz + YAML and loaded through the scene loader; `load`
    scales the nodal loads and `fy` is the yield force (the end-to-end runs are long: at full load
    and fy the lattice yields into a mechanism)."""
    from tools.scene_gen import lattice
    top = ny * (nx + 1)
    loads = [(top + i, (300.0 * load, -500.0 * load)) for i in range(0, nx + 1, max(1, nx // 8))]
    return lattice_scene(folder, "lat", lattice(nx, ny), f"lattice {nx}x{ny}", loads, fy, damping)


def calibrate(sim, steps, budget=0.25):
    """Warm up (compile) and return the block length: `steps`, fewer when a probe shows a block
    would take over 2× `budget` (a slow backend, e.g. Vulkan on a software device)."""
    sim.advance(1)
    _sync()               # a GPU backend returns before the work is done: time to the sync
    t0 = time.perf_counter()
    probe = max(1, min(steps, 4))
    sim.advance(probe)
    _sync()
    per = (time.perf_counter() - t0) / probe
    steps = max(1, min(steps, int(2 * budget / max(per, 1e-12))))
    sim.advance(max(1, steps // 4))
    _sync()
    return steps


def time_block(sim, steps):
    """Seconds per step over one block of `steps` steps."""
    t0 = time.perf_counter()
    sim.advance(steps)
    _sync()
    return (time.perf_counter() - t0) / steps


def _sync():
    import taichi as ti
    ti.sync()


def steps_for(size, budget=0.25, rate=1.5e8):
    return int(max(5, min(20000, budget * rate / max(size, 1))))
