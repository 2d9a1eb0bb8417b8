format: fpm-scene/1
name: Propped cantilever
description: >-
  A 6 m beam fixed at A and on a roller at B, 40 kN at mid-span. Closed forms: the fixed-end
  moment 3PL/16 = 45 kN m (tension on top), the prop's reaction 5P/16 = 12.5 kN, the moment
  under the load 5PL/32 = 37.5 kN m (tension underneath).
simulation: {dt: auto, duration: 3.0, stop: equilibrium, tolerance: 1.0e-7}
materials:
  ipe300: {type: beam, EA: 1.13e9, EI: 1.756e7, mass_per_length: 42.2, damping: 2.0e5}
particles:
  - {id: A, pos: [0.0, 0.0], support: fixed}
  - {id: C, pos: [1.5, 0.0]}
  - {id: M, pos: [3.0, 0.0]}
  - {id: E, pos: [4.5, 0.0]}
  - {id: B, pos: [6.0, 0.0], support: [y]}
rods:
  - {id: AC, nodes: [A, C], material: ipe300}
  - {id: CM, nodes: [C, M], material: ipe300}
  - {id: ME, nodes: [M, E], material: ipe300}
  - {id: EB, nodes: [E, B], material: ipe300}
loads:
  - {node: M, force: [0.0, -4.0e4], ramp: 0.2}
view: {scale: 60}
