"""Scenes a lecturer would write, for the picture tests (docs/pictures.md): a ball dropped on a
Warren bridge, a truss of a given number of rods, a 3D cantilever boom far from yield."""
from __future__ import annotations

import os


def warren_ball(folder, scale=20, mass=800.0, name="Ball on a Warren bridge", panels=4, drop=2.0):
    """A Warren bridge of `panels` 3 m panels, 2.5 m deep (pinned left, roller right), its top
    joints 0.1 m discs; an 800 kg ball of radius 0.3 m dropped from `drop` m above the joint T1;
    gravity, collisions, damping; view.scale `scale`."""
    L, h = 3.0, 2.5
    n = panels
    ps = [f"  - {{id: B{i}, pos: [{i * L}, 0.0]{', support: [x, y]' if i == 0 else ', support: [y]' if i == n else ''}}}"
          for i in range(n + 1)]
    ps += [f"  - {{id: T{i}, pos: [{i * L + L / 2}, {h}], radius: 0.1}}" for i in range(n)]
    ps.append(f"  - {{id: ball, pos: [{1 * L + L / 2}, {h + 0.1 + 0.3 + drop}], mass: {mass}, radius: 0.3}}")
    rods = []
    for i in range(n):
        rods += [f"  - {{id: B{i}B{i + 1}, nodes: [B{i}, B{i + 1}], material: steel}}",
                 f"  - {{id: B{i}T{i}, nodes: [B{i}, T{i}], material: steel}}",
                 f"  - {{id: T{i}B{i + 1}, nodes: [T{i}, B{i + 1}], material: steel}}"]
        if i < n - 1:
            rods.append(f"  - {{id: T{i}T{i + 1}, nodes: [T{i}, T{i + 1}], material: steel}}")
    path = os.path.join(folder, "warren_ball.yaml")
    with open(path, "w") as fh:
        fh.write("format: fpm-scene/1\n"
                 f"name: {name}\n"
                 "simulation: {dt: auto, integrator: verlet, duration: 1.5}\n"
                 "gravity: [0, -9.81]\n"
                 "collisions: {restitution: 0.5}\n"
                 "materials:\n  steel: {EA: 4.0e8, damping: 2.0e4, mass_per_length: 40.0}\n"
                 "particles:\n" + "\n".join(ps) + "\nrods:\n" + "\n".join(rods) +
                 f"\nview: {{scale: {scale}, force_unit: kN}}\n")
    return path


def cantilever_boom(folder, bays=8, load=11.75e3):
    """A 3D cantilever boom: a 1 m square section, `bays` bays of 1.5 m, fixed at x = 0, two
    downward loads at the tip. Chords yield at 900 kN, the web at 400 kN; at 11.75 kN per tip
    joint the root chords carry 141 kN (bays × 1.5 m × 23.5 kN / 1 m / 2)."""
    L, b = 1.5, 1.0
    ps, rods = [], []
    corner = [(0, 0), (b, 0), (b, b), (0, b)]
    for i in range(bays + 1):
        for c, (y, z) in enumerate(corner):
            sup = ", support: [x, y, z]" if i == 0 else ""
            ps.append(f"  - {{id: N{i}{c}, pos: [{i * L}, {y}, {z}]{sup}}}")
    for i in range(bays):
        for c in range(4):
            rods.append(f"  - {{id: C{i}{c}, nodes: [N{i}{c}, N{i + 1}{c}], material: chord}}")
            rods.append(f"  - {{id: D{i}{c}, nodes: [N{i}{c}, N{i + 1}{(c + 1) % 4}], material: web}}")
        for c in range(4):
            rods.append(f"  - {{id: R{i + 1}{c}, nodes: [N{i + 1}{c}, N{i + 1}{(c + 1) % 4}], material: web}}")
        rods.append(f"  - {{id: X{i + 1}, nodes: [N{i + 1}0, N{i + 1}2], material: web}}")
    path = os.path.join(folder, "boom.yaml")
    with open(path, "w") as fh:
        fh.write("format: fpm-scene/1\nname: Cantilever boom\ndimension: 3\n"
                 "simulation: {dt: auto, integrator: verlet, duration: 2.0, stop: equilibrium, tolerance: 1.0e-6}\n"
                 "materials:\n"
                 "  chord: {EA: 2.0e9, damping: 4.0e4, mass_per_length: 30.0, yield_tension: 9.0e5, yield_compression: 9.0e5}\n"
                 "  web: {EA: 8.0e8, damping: 2.0e4, mass_per_length: 12.0, yield_tension: 4.0e5, yield_compression: 4.0e5}\n"
                 "particles:\n" + "\n".join(ps) + "\nrods:\n" + "\n".join(rods) +
                 f"\nloads:\n  - {{node: N{bays}0, force: [0, 0, {-load}], ramp: 0.5}}\n"
                 f"  - {{node: N{bays}1, force: [0, 0, {-load}], ramp: 0.5}}\n"
                 "view: {scale: 50, force_unit: kN, camera: {azimuth: -60, elevation: 20}}\n")
    return path


def pratt_girder(folder, panels=9, crossed=3, name="Pratt girder"):
    """A rectangular Pratt girder of `panels` 2 m panels, 2 m deep, pinned at B0, roller at the
    far end, with counter-diagonals in its `crossed` middle panels: 4 × panels + 1 + crossed rods
    (40 for 9 panels, 3 crossed). Deck loads of 20 kN."""
    n, L, h = panels, 2.0, 2.0
    ps = [f"  - {{id: B{i}, pos: [{i * L}, 0.0]{', support: [x, y]' if i == 0 else ', support: [y]' if i == n else ''}}}"
          for i in range(n + 1)] + [f"  - {{id: T{i}, pos: [{i * L}, {h}]}}" for i in range(n + 1)]
    rods = [f"  - {{id: B{i}B{i + 1}, nodes: [B{i}, B{i + 1}], material: steel}}" for i in range(n)]
    rods += [f"  - {{id: T{i}T{i + 1}, nodes: [T{i}, T{i + 1}], material: steel}}" for i in range(n)]
    rods += [f"  - {{id: B{i}T{i}, nodes: [B{i}, T{i}], material: steel}}" for i in range(n + 1)]
    rods += [f"  - {{id: T{i}B{i + 1}, nodes: [T{i}, B{i + 1}], material: steel}}" if i < n / 2 else
             f"  - {{id: B{i}T{i + 1}, nodes: [B{i}, T{i + 1}], material: steel}}" for i in range(n)]
    first = (n - crossed) // 2
    for i in range(first, first + crossed):        # the other diagonal of the middle panels
        rods.append(f"  - {{id: B{i}T{i + 1}, nodes: [B{i}, T{i + 1}], material: steel}}" if i < n / 2 else
                    f"  - {{id: T{i}B{i + 1}, nodes: [T{i}, B{i + 1}], material: steel}}")
    loads = [f"  - {{node: B{i}, force: [0, -20.0e3], ramp: 0.5}}" for i in range(1, n)]
    path = os.path.join(folder, "pratt_girder.yaml")
    with open(path, "w") as fh:
        fh.write(f"format: fpm-scene/1\nname: {name}\n"
                 "simulation: {dt: auto, integrator: verlet, duration: 1.5, stop: equilibrium, tolerance: 1.0e-6}\n"
                 "materials:\n  steel: {EA: 4.0e9, damping: 1.0e5, mass_per_length: 50.0}\n"
                 "particles:\n" + "\n".join(ps) + "\nrods:\n" + "\n".join(rods) +
                 "\nloads:\n" + "\n".join(loads) + "\nview: {scale: 100, force_unit: kN}\n")
    return path


def howe_roof(folder, panels=6, name="Howe roof truss"):
    """A Howe roof truss: `panels` 1.5 m panels, rise 3 m at the ridge; bottom chord, two rafters,
    verticals and diagonals sloping down towards the middle: 4 × panels − 3 rods (21 for 6
    panels). Purlin loads of 8 kN on the rafter joints."""
    n, L, rise = panels, 1.5, 3.0
    half = n // 2
    ps = [f"  - {{id: L{i}, pos: [{i * L}, 0.0]{', support: [x, y]' if i == 0 else ', support: [y]' if i == n else ''}}}"
          for i in range(n + 1)]
    ps += [f"  - {{id: U{i}, pos: [{i * L}, {rise * min(i, n - i) / half:.6g}]}}" for i in range(1, n)]
    top = ["L0"] + [f"U{i}" for i in range(1, n)] + [f"L{n}"]
    rods = [f"  - {{id: L{i}L{i + 1}, nodes: [L{i}, L{i + 1}], material: steel}}" for i in range(n)]
    rods += [f"  - {{id: {top[i]}{top[i + 1]}, nodes: [{top[i]}, {top[i + 1]}], material: steel}}" for i in range(n)]
    rods += [f"  - {{id: L{i}U{i}, nodes: [L{i}, U{i}], material: steel}}" for i in range(1, n)]
    rods += [f"  - {{id: U{i}L{i + 1}, nodes: [U{i}, L{i + 1}], material: steel}}" for i in range(1, half)]
    rods += [f"  - {{id: U{i}L{i - 1}, nodes: [U{i}, L{i - 1}], material: steel}}" for i in range(half + 1, n)]
    loads = [f"  - {{node: U{i}, force: [0, -8.0e3], ramp: 0.5}}" for i in range(1, n)]
    path = os.path.join(folder, "howe_roof.yaml")
    with open(path, "w") as fh:
        fh.write(f"format: fpm-scene/1\nname: {name}\n"
                 "simulation: {dt: auto, integrator: verlet, duration: 1.5, stop: equilibrium, tolerance: 1.0e-6}\n"
                 "materials:\n  steel: {EA: 5.0e8, damping: 3.0e4, mass_per_length: 30.0}\n"
                 "particles:\n" + "\n".join(ps) + "\nrods:\n" + "\n".join(rods) +
                 "\nloads:\n" + "\n".join(loads) + "\nview: {scale: 100, force_unit: kN}\n")
    return path
