format: fpm-scene/1
name: Portal frame under sway and gravity
description: >-
  A fixed-base portal, 6 m wide and 4 m high (IPE 300 columns, a stiffer girder), with 20 kN of
  wind at the top of the left column and 50 kN at mid-span. The girder sags under the load and
  the frame sways to the right; the bending moment diagram shows hogging at the knees and the
  fixed bases resisting the sway. `fpm check`: indeterminate to degree 3.
simulation: {dt: auto, duration: 3.0, stop: equilibrium, tolerance: 1.0e-7}
materials:
  column: {type: beam, EA: 1.13e9, EI: 1.756e7, mass_per_length: 42.2, damping: 2.0e4}
  girder: {type: beam, EA: 1.6e9, EI: 3.5e7, mass_per_length: 60.0, damping: 2.0e4}
particles:
  - {id: A, pos: [0.0, 0.0], support: fixed}
  - {id: B, pos: [0.0, 4.0]}
  - {id: M, pos: [3.0, 4.0]}
  - {id: C, pos: [6.0, 4.0]}
  - {id: D, pos: [6.0, 0.0], support: fixed}
rods:
  - {id: AB, nodes: [A, B], material: column}
  - {id: BM, nodes: [B, M], material: girder}
  - {id: MC, nodes: [M, C], material: girder}
  - {id: DC, nodes: [D, C], material: column}
loads:
  - {node: B, force: [2.0e4, 0.0], ramp: 0.3}
  - {node: M, force: [0.0, -5.0e4], ramp: 0.3}
view: {scale: 100}
