"""Generators for the large scenes (written as .npz beside a YAML file, SPEC §2 `arrays:`).

    python -m tools.scene_gen disc-box scenes/disc_box.npz --n 1000
    python -m tools.scene_gen lattice out/lattice.npz --nx 500 --ny 500
"""
import argparse
import sys

import numpy as np


def disc_box(n, box=(-5.0, -5.0, 5.0, 5.0), radius=0.1, speed=1.0, seed=1):
    """n discs on a jittered grid inside the box (no overlaps), random velocities."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = box
    side = int(np.ceil(np.sqrt(n)))
    gx = np.linspace(x0 + 2 * radius, x1 - 2 * radius, side)
    gy = np.linspace(y0 + 2 * radius, y1 - 2 * radius, side)
    pts = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)[:n]
    gap = min(gx[1] - gx[0], gy[1] - gy[0]) - 2 * radius
    pts = pts + rng.uniform(-0.4 * gap, 0.4 * gap, pts.shape)
    vel = rng.normal(0.0, speed, (n, 2))
    return {"particle_pos": pts, "particle_vel": vel, "particle_mass": np.ones(n),
            "particle_radius": np.full(n, radius)}


def lattice(nx, ny, spacing=1.0):
    """A braced square lattice: (nx+1)·(ny+1) nodes, horizontal, vertical and one diagonal per
    cell (≈ 3·nx·ny rods); the bottom row is pinned."""
    ix, iy = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="xy")
    pos = np.stack([ix.ravel() * spacing, iy.ravel() * spacing], axis=1).astype(float)
    idx = lambda i, j: j * (nx + 1) + i
    rods = []
    I, J = np.meshgrid(np.arange(nx), np.arange(ny + 1), indexing="xy")
    rods.append(np.stack([idx(I, J).ravel(), idx(I + 1, J).ravel()], 1))
    I, J = np.meshgrid(np.arange(nx + 1), np.arange(ny), indexing="xy")
    rods.append(np.stack([idx(I, J).ravel(), idx(I, J + 1).ravel()], 1))
    I, J = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    rods.append(np.stack([idx(I, J).ravel(), idx(I + 1, J + 1).ravel()], 1))
    support = np.zeros((len(pos), 2), bool)
    support[: nx + 1] = True
    return {"particle_pos": pos, "particle_support": support,
            "rod_nodes": np.concatenate(rods).astype(np.int64)}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m tools.scene_gen")
    p.add_argument("kind", choices=("disc-box", "lattice"))
    p.add_argument("output")
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--nx", type=int, default=10)
    p.add_argument("--ny", type=int, default=10)
    a = p.parse_args(argv)
    data = disc_box(a.n) if a.kind == "disc-box" else lattice(a.nx, a.ny)
    np.savez(a.output, **data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
