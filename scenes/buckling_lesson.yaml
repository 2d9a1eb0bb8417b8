format: fpm-scene/1
name: Hyperstatic square, a slender diagonal buckles
description: >
  The hyperstatic square of the paper loaded downwards at C, raised slowly from 0 to 300 kN
  over 30 s, with a slender diagonal AC (EI = 55 kN m², Euler load π²EI/L0² = 120.6 kN, far
  below its 215 kN yield force). The exact event-to-event solution: AC buckles first at
  141.3 kN while every other rod is elastic; the square, once redundant, still carries more
  load with AC holding its Euler load, until BD yields at 237.3 kN and it becomes a mechanism.
simulation:
  dt: auto
  integrator: verlet
  duration: 30.0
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
  - {id: AC, nodes: [A, C], material: steel, EI: 5.5e4}
  - {id: BD, nodes: [B, D], material: steel}
loads:
  - {node: C, force: [0.0, -300.0e3], ramp: 30.0}
history:
  every: 100
  probes:
    - {node: C, quantity: displacement}
    - {rod: AC, quantity: force}
    - {rod: AC, quantity: plastic_strain}
    - {rod: BD, quantity: plastic_strain}
view: {scale: 20, force_unit: kN, frames: 120}
