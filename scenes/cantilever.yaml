format: fpm-scene/1
name: Cantilever
description: >-
  A 3 m steel cantilever (IPE 300, EI = 1.756e7 N m²) with 10 kN at its tip. Closed forms:
  tip deflection PL³/3EI = 5.13 mm, tip rotation PL²/2EI = 2.56e-3 rad, fixed-end moment
  PL = 30 kN m, the moment falling linearly to zero at the tip (tension on top).
simulation: {dt: auto, duration: 3.0, stop: equilibrium, tolerance: 1.0e-7}
materials:
  ipe300: {type: beam, EA: 1.13e9, EI: 1.756e7, mass_per_length: 42.2, damping: 2.0e5}
particles:
  - {id: A, pos: [0.0, 0.0], support: fixed}
  - {id: B, pos: [1.0, 0.0]}
  - {id: C, pos: [2.0, 0.0]}
  - {id: D, pos: [3.0, 0.0]}
rods:
  - {id: AB, nodes: [A, B], material: ipe300}
  - {id: BC, nodes: [B, C], material: ipe300}
  - {id: CD, nodes: [C, D], material: ipe300}
loads:
  - {node: D, force: [0.0, -1.0e4], ramp: 0.2}
view: {scale: 60}
