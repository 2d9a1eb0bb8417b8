format: fpm-scene/1
name: Hyperstatic square to collapse
description: >
  The hyperstatic square with its load ramped to 400 kN: CD yields first, then the diagonals,
  and a mechanism forms: the run must stop and say so, not run away or produce NaNs.
simulation: {dt: auto, integrator: verlet, duration: 6.0}
materials:
  steel: {EA: 1.6464e8, yield_tension: 2.15e5, yield_compression: 2.15e5,
          damping: 2.0e4, mass_per_length: 6.15}
particles:
  - {id: A, pos: [0.0, 0.0], support: [x, y]}
  - {id: B, pos: [1.5, 0.0]}
  - {id: C, pos: [1.5, 1.5]}
  - {id: D, pos: [0.0, 1.5], support: [x]}
rods:
  - {id: AB, nodes: [A, B], material: steel}
  - {id: BC, nodes: [B, C], material: steel}
  - {id: CD, nodes: [C, D], material: steel}
  - {id: DA, nodes: [D, A], material: steel}
  - {id: AC, nodes: [A, C], material: steel}
  - {id: BD, nodes: [B, D], material: steel}
loads:
  - {node: C, force: [400.0e3, 0.0], ramp: 2.0}
view: {scale: 10, force_unit: kN}
