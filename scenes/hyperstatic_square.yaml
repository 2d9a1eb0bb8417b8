format: fpm-scene/1
name: Hyperstatic square
description: >
  The paper's section 3.2 structure (Table 3): a 1.5 m square with both diagonals, one internal
  redundancy. A pinned, D on a roller that restrains x; a horizontal load at C ramped to 260 kN.
  The linear solution puts 0.896·P in CD, so CD yields first (at P = 240 kN) and no mechanism forms.
simulation:
  dt: auto
  integrator: verlet
  precision: f64
  duration: 6.0
  stop: equilibrium
  tolerance: 1.0e-7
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
  - {node: C, force: [260.0e3, 0.0], ramp: 2.0}
history:
  every: 200
  probes: [{node: C, quantity: displacement}, {rod: CD, quantity: force}]
view: {scale: 100, force_unit: kN}
