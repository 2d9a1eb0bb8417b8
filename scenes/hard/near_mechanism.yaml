format: fpm-scene/1
name: Near-mechanism
description: >
  A 2 m square frame whose only bracing diagonal is a million times softer than its sides: the
  stiffness ratio puts ω_max/ω_min near 1e3. The run must stay stable and reach the
  direct-stiffness equilibrium (static mode: dynamic relaxation).
simulation: {dt: auto, mode: static, stop: equilibrium, tolerance: 1.0e-9}
materials:
  side: {EA: 1.0e9}
particles:
  - {id: A, pos: [0.0, 0.0], support: [x, y]}
  - {id: B, pos: [2.0, 0.0], mass: 10.0, support: [y]}
  - {id: C, pos: [2.0, 2.0], mass: 10.0}
  - {id: D, pos: [0.0, 2.0], mass: 10.0}
rods:
  - {id: AB, nodes: [A, B], material: side}
  - {id: BC, nodes: [B, C], material: side}
  - {id: CD, nodes: [C, D], material: side}
  - {id: DA, nodes: [D, A], material: side}
  - {id: AC, nodes: [A, C], EA: 1.0e3}
loads:
  - {node: D, force: [0.1, 0.0]}    # small: the sway stays in the linear range
