format: fpm-scene/1
name: Hyperstatic square to collapse
description: >
  The lesson of the paper's section 3.2: the hyperstatic square with its load raised slowly
  from 0 to 450 kN over 30 s. The exact event-to-event solution: CD yields first at 239.8 kN;
  with one redundancy no mechanism forms; AC and BD yield together at 367.0 kN and the square
  becomes a mechanism (the run then stops with the diagnosis).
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
  - {id: AC, nodes: [A, C], material: steel}
  - {id: BD, nodes: [B, D], material: steel}
loads:
  - {node: C, force: [450.0e3, 0.0], ramp: 30.0}
history:
  every: 100
  probes:
    - {node: C, quantity: displacement}
    - {rod: CD, quantity: plastic_strain}
    - {rod: AC, quantity: plastic_strain}
    - {rod: BD, quantity: plastic_strain}
view: {scale: 20, force_unit: kN, frames: 120}
