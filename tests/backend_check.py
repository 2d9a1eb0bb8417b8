"""Run in a subprocess by test_backends.py (one Taichi backend per process): the engine's parallel
layouts on another backend against the NumPy reference step, and a paper collision case.

    python tests/backend_check.py vulkan     → one JSON line on stdout
"""
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main(arch):
    import numpy as np
    from tools.backend import actual_arch, init
    init(arch)
    out = {"requested": arch, "ran_on": actual_arch(), "layouts": {}}
    if out["ran_on"] in ("x64", "arm64"):
        print(json.dumps(out))          # no such backend here: Taichi fell back to the CPU
        return 0
    from engine.core import reference
    from engine.model.model import build_model
    from engine.model.scene import load_scene
    from engine.run.runner import make_simulation, run, settings_for
    from engine.core.simulation import Simulation
    from tests.test_effects import random_truss
    m = build_model(random_truss(seed=3, n=24))
    eff = frozenset({"gravity", "loads", "rods", "plasticity", "damping"})
    for layout, track in (("gather", False), ("gather", True), ("atomic", False)):
        sim = Simulation(m, effects=eff, dt=2e-4, layout=layout, stop_equilibrium=track)
        sim.set_equilibrium_threshold(-1.0)
        st = m.state()
        a, st = reference.initial_accel(m, st, eff)
        sim.advance(100)
        for _ in range(100):
            st, a, F, R = reference.step(m, st, a, 2e-4, "verlet", eff)
        got = sim.get_state()
        out["layouts"][f"{sim.layout}{'+residual' if track else ''}"] = {
            "x": float(np.abs(got.x - st.x).max() / np.abs(st.x).max()),
            "v": float(np.abs(got.v - st.v).max() / np.abs(st.v).max()),
            "eps_p": float(np.abs(got.eps_p - st.eps_p).max()),
            "yielded": bool(np.any(st.eps_p != 0)),
            "rod_force": float(np.abs(sim.derived()["rod_force"] - F).max() / np.abs(F).max())}
    scene = load_scene(os.path.join(ROOT, "scenes", "collision_vi.yaml"))
    cm = build_model(scene)
    cs = settings_for(scene, cm)
    csim = make_simulation(cm, cs)
    res = run(csim, cs)
    out["collision_vi"] = {"layout": csim.layout, "v": res.state.v.tolist()}
    scene = load_scene(os.path.join(ROOT, "scenes", "disc_box.yaml"))     # 1,000 discs, 1 s
    dm = build_model(scene)
    ds = settings_for(scene, dm, duration=1.0)
    dsim = make_simulation(dm, ds)
    res = run(dsim, ds)
    x = res.state.x
    gap = np.hypot(*(x[:, None, :] - x[None, :, :]).transpose(2, 0, 1)) - (dm.radius[:, None] + dm.radius[None, :])
    np.fill_diagonal(gap, np.inf)
    k0 = 0.5 * (dm.mass[:, None] * dm.v0 ** 2).sum()
    out["disc_box"] = {"layout": dsim.layout, "steps": res.steps, "max_overlap_over_r": float(-gap.min() / dm.radius.min()),
                       "kinetic_over_initial": res.energy["kinetic"] / k0,
                       "inside": bool(np.all(np.abs(x) <= 5.0 - dm.radius[:, None] + 1e-12))}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
