format: fpm-scene/1
name: Two-bay frame collapsing
description: >-
  A fixed-base two-bay frame (bays 6 m, height 4 m, every member Mp = 223 kN m) under wind H at
  the top left and a load V at each mid-span, H = V, both growing to 250 kN over 4 s. Virtual
  work: the beam mechanisms need V = 8Mp/L = 297 kN, the sway H = 6Mp/h = 334 kN, the sway with
  one bay's beam mechanism H = V = 9Mp/(h + L/2) = 287 kN, the combined one with both bays
  (hinges at the three bases, both mid-spans and the right end of each girder)
  H·h + 2·V·L/2 = 11Mp, H = V = 245 kN: it governs, and the frame collapses by it.
simulation: {dt: auto, duration: 6.0}
materials:
  ipe300: {type: beam, EA: 1.13e9, EI: 1.756e7, mass_per_length: 42.2, damping: 4.0e4,
           plastic_moment: 2.23e5}
particles:
  - {id: A, pos: [0.0, 0.0], support: fixed}
  - {id: B, pos: [0.0, 4.0]}
  - {id: M1, pos: [3.0, 4.0]}
  - {id: C, pos: [6.0, 4.0]}
  - {id: M2, pos: [9.0, 4.0]}
  - {id: E, pos: [12.0, 4.0]}
  - {id: D, pos: [6.0, 0.0], support: fixed}
  - {id: F, pos: [12.0, 0.0], support: fixed}
rods:
  - {id: AB, nodes: [A, B], material: ipe300}
  - {id: DC, nodes: [D, C], material: ipe300}
  - {id: FE, nodes: [F, E], material: ipe300}
  - {id: BM1, nodes: [B, M1], material: ipe300}
  - {id: M1C, nodes: [M1, C], material: ipe300}
  - {id: CM2, nodes: [C, M2], material: ipe300}
  - {id: M2E, nodes: [M2, E], material: ipe300}
loads:
  - {node: B, force: [2.5e5, 0.0], ramp: 4.0}
  - {node: M1, force: [0.0, -2.5e5], ramp: 4.0}
  - {node: M2, force: [0.0, -2.5e5], ramp: 4.0}
view: {scale: 1}
