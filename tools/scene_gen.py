"""Generators for the large scenes (written as .npz beside a YAML file, docs/scene-format.md `arrays:`).

    python -m tools.scene_gen disc-box scenes/disc_box.npz --n 1000
    python -m tools.scene_gen lattice out/lattice.npz --nx 500 --ny 500
    python -m tools.scene_gen lattice3d out/lattice3d.npz --nx 55 --ny 55 --nz 55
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


def lattice3d(nx, ny, nz, spacing=1.0):
    """A braced cubic space lattice (dimension: 3): (nx+1)·(ny+1)·(nz+1) nodes, the edges along
    x, y and z and one diagonal on every face of every cell, boundary faces included (≈ 6·nx·ny·nz
    rods): each cell a polyhedron with triangulated faces, so the whole is rigid; the bottom
    layer (z = 0) is pinned."""
    shape = (nx + 1, ny + 1, nz + 1)
    ix, iy, iz = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    pos = np.stack([ix.ravel(), iy.ravel(), iz.ravel()], axis=1).astype(float) * spacing
    idx = lambda i, j, k: (i * shape[1] + j) * shape[2] + k

    def grid(ni, nj, nk):
        return np.meshgrid(np.arange(ni), np.arange(nj), np.arange(nk), indexing="ij")

    rods = []
    for (a, b, c), (di, dj, dk) in (
            (grid(nx, ny + 1, nz + 1), (1, 0, 0)), (grid(nx + 1, ny, nz + 1), (0, 1, 0)),
            (grid(nx + 1, ny + 1, nz), (0, 0, 1)),                              # edges
            (grid(nx, ny, nz + 1), (1, 1, 0)), (grid(nx, ny + 1, nz), (1, 0, 1)),
            (grid(nx + 1, ny, nz), (0, 1, 1))):                                  # face diagonals
        rods.append(np.stack([idx(a, b, c).ravel(), idx(a + di, b + dj, c + dk).ravel()], 1))
    support = np.zeros((len(pos), 3), bool)
    support[iz.ravel() == 0] = True
    return {"particle_pos": pos, "particle_support": support,
            "rod_nodes": np.concatenate(rods).astype(np.int64)}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m tools.scene_gen")
    p.add_argument("kind", choices=("disc-box", "lattice", "lattice3d"))
    p.add_argument("output")
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--nx", type=int, default=10)
    p.add_argument("--ny", type=int, default=10)
    p.add_argument("--nz", type=int, default=10)
    a = p.parse_args(argv)
    data = (disc_box(a.n) if a.kind == "disc-box" else lattice(a.nx, a.ny) if a.kind == "lattice"
            else lattice3d(a.nx, a.ny, a.nz))
    np.savez(a.output, **data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
