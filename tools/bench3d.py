"""`fpm bench`'s space-lattice table: rod-updates per second of a 3D braced lattice beside the 2D
lattice of about as many rods, the same effects (rods, loads, plasticity, damping) and each
layout, timed in one process, a 2D and a 3D block back to back in every round, so that a slow
spell of a shared machine falls on both alike. `fpm bench --only-3d` runs it alone.
"""
import os
import time

SIZES = ((577, 577), 55)          # 2D 577×577: 999,941 rods; 3D 55³: 1,025,640 rods
QUICK = ((100, 100), 17)          # 29,900 and 30,600 rods
LAYOUTS = ("auto", "atomic", "gather")


def lattice3d_model(n, folder, load=1.0, fy=2.0e3, damping=50.0):
    """The n×n×n braced space lattice (tools/scene_gen.lattice3d) as .npz + YAML, through the
    scene loader, with the 2D bench lattice's material and loads on a grid of top-layer joints
    (a sideways and a downward part, as in 2D, plus one along y)."""
    from tools.bench_common import lattice_scene
    from tools.scene_gen import lattice3d
    top = lambda i, j: (i * (n + 1) + j) * (n + 1) + n
    step = max(1, n // 8)
    loads = [(top(i, j), (300.0 * load, 200.0 * load, -500.0 * load))
             for i in range(0, n + 1, step) for j in range(0, n + 1, step)]
    _, model, seconds = lattice_scene(folder, "lat3d", lattice3d(n, n, n), f"space lattice {n}x{n}x{n}",
                                      loads, fy, damping, extra="dimension: 3\n")
    return model, seconds


def bench_3d(sizes, repeats, tmp, log, layouts=LAYOUTS):
    """Rows {layout, rods_2d, rods_3d, rate_2d, rate_3d, ratio, ratio_range} [rod-updates/s]:
    every simulation of both lattices timed block by block, each round taking the 2D and the 3D
    block of one layout back to back (2D first in even rounds, 3D first in odd ones); the rates
    are medians over the rounds, `ratio` the median of each round's 3D/2D ratio (so a slow spell
    of the shared machine falls on both), `ratio_range` its spread."""
    import statistics
    from engine.model.effects import infer_effects
    from engine.core.simulation import Simulation
    from engine.run.stability import auto_dt
    from tools.bench_common import calibrate, lattice_model, steps_for, time_block
    (nx, ny), n = sizes
    _, m2, _ = lattice_model(nx, ny, tmp)
    m3, load_s = lattice3d_model(n, tmp)
    sims, chosen = [], {}           # chosen[(dim, name)] → index into sims
    for model in (m2, m3):
        eff = infer_effects(model)
        dt = auto_dt(model, eff, 1.0)
        for name in layouts:
            same = [k for (d, _), k in chosen.items() if d == model.dim and sims[k].layout == name]
            if same:                        # auto already chose this layout: time it once
                chosen[(model.dim, name)] = same[0]
                continue
            sims.append(Simulation(model, effects=eff, dt=dt, layout=name))
            chosen[(model.dim, name)] = len(sims) - 1
    lengths = [calibrate(sim, steps_for(max(m2.n_rods, m3.n_rods))) for sim in sims]
    times = [[] for _ in sims]
    # each round: the pairs (2D, 3D) of one layout back to back, in turn 2D first and 3D first
    pairs = list(dict.fromkeys((chosen[(2, name)], chosen[(3, name)]) for name in layouts))
    for r in range(max(1, repeats)):
        for k2, k3 in pairs:
            for k in ((k2, k3) if r % 2 == 0 else (k3, k2)):
                if len(times[k]) == r:          # a simulation in two pairs: once a round
                    times[k].append(time_block(sims[k], lengths[k]))
    rows, seen = [], set()
    for name in layouts:
        k2, k3 = chosen[(2, name)], chosen[(3, name)]
        if (k2, k3) in seen:                # the same pair as auto's: one row
            continue
        seen.add((k2, k3))
        t2, t3 = statistics.median(times[k2]), statistics.median(times[k3])
        ratios = [(m3.n_rods / b) / (m2.n_rods / a) for a, b in zip(times[k2], times[k3])]
        row = {"layout": name, "layout_2d": sims[k2].layout, "layout_3d": sims[k3].layout,
               "rods_2d": m2.n_rods, "rods_3d": m3.n_rods,
               "particles_2d": m2.n_particles, "particles_3d": m3.n_particles,
               "step_s_2d": t2, "step_s_3d": t3, "rate_2d": m2.n_rods / t2, "rate_3d": m3.n_rods / t3,
               "ratio": statistics.median(ratios), "ratio_range": [min(ratios), max(ratios)],
               "rounds": len(ratios), "bytes_per_rod_2d": sims[k2].memory_bytes() / m2.n_rods,
               "bytes_per_rod_3d": sims[k3].memory_bytes() / m3.n_rods, "load_s_3d": load_s}
        rows.append(row)
        log(f"space lattice {m3.n_rods:>9,} rods {row['layout_3d']:7s} {row['rate_3d'] / 1e6:8.1f} M rod-updates/s;  "
            f"2D {m2.n_rods:,} rods {row['layout_2d']:7s} {row['rate_2d'] / 1e6:8.1f} M/s;  "
            f"3D/2D {row['ratio']:.2f} ({min(ratios):.2f}–{max(ratios):.2f} over {len(ratios)} rounds)")
    return rows


def markdown_3d(rows) -> list:
    if not rows:
        return []
    r0 = rows[0]
    out = ["", f"Space lattice against the planar one (3D: {r0['rods_3d']:,} rods, {r0['particles_3d']:,} joints; "
           f"2D: {r0['rods_2d']:,} rods, {r0['particles_2d']:,} joints; rods, loads, plasticity, damping; "
           "timed in turn in one process):", "",
           "| layout (2D / 3D) | 2D M rod-updates/s | 3D M rod-updates/s | 3D / 2D (median of rounds) | range | bytes/rod 2D / 3D |",
           "|---|---:|---:|---:|---|---:|"]
    out += [f"| {r['layout']}: {r['layout_2d']} / {r['layout_3d']} | {r['rate_2d'] / 1e6:.1f} | {r['rate_3d'] / 1e6:.1f} | "
            f"{r['ratio']:.2f} | {r['ratio_range'][0]:.2f}–{r['ratio_range'][1]:.2f} | "
            f"{r['bytes_per_rod_2d']:.0f} / {r['bytes_per_rod_3d']:.0f} |" for r in rows]
    return out
