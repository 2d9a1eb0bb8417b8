format: fpm-scene/1
name: Continuous beam over three supports
description: >-
  Two 5 m spans (a pin at A, rollers at B and C), 40 kN at each mid-span. The beam hogs over the
  middle support: M_B = 3PL/16 = 37.5 kN m (tension on top), 31.25 kN m of sagging under each
  load (5PL/32), the reactions 5P/16 = 12.5 kN at the ends and 22P/16 = 55 kN in the middle.
simulation: {dt: auto, duration: 3.0, stop: equilibrium, tolerance: 1.0e-7}
materials:
  ipe300: {type: beam, EA: 1.13e9, EI: 1.756e7, mass_per_length: 42.2, damping: 2.0e5}
particles:
  - {id: A, pos: [0.0, 0.0], support: [x, y]}
  - {id: M1, pos: [2.5, 0.0]}
  - {id: B, pos: [5.0, 0.0], support: [y]}
  - {id: M2, pos: [7.5, 0.0]}
  - {id: C, pos: [10.0, 0.0], support: [y]}
rods:
  - {id: AM1, nodes: [A, M1], material: ipe300}
  - {id: M1B, nodes: [M1, B], material: ipe300}
  - {id: BM2, nodes: [B, M2], material: ipe300}
  - {id: M2C, nodes: [M2, C], material: ipe300}
loads:
  - {node: M1, force: [0.0, -4.0e4], ramp: 0.2}
  - {node: M2, force: [0.0, -4.0e4], ramp: 0.2}
view: {scale: 100}
