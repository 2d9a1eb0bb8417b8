format: fpm-scene/1
name: Pratt truss, sudden loss of a diagonal
description: >
  A six-panel Pratt truss, 24 m span, 4 m deep, with counter-diagonals in its two middle panels
  (statically indeterminate to degree 2). Deck loads of 60 kN at L1 to L5 are ramped in over
  1 s; at t = 3 s the main diagonal U2L3 is lost. Its counter L2U3 takes over, and the lightly
  damped truss (about 2% of critical in its first modes) overshoots the new static forces by
  nearly the whole change: compare the histories with the static lines (fpm lesson --remove).
simulation:
  dt: auto
  integrator: verlet
  duration: 5.0
materials:
  steel: {EA: 2.0e9, damping: 1.0e5, mass_per_length: 78.5}
particles:
  - {id: L0, pos: [0.0, 0.0], support: [x, y]}
  - {id: L1, pos: [4.0, 0.0], mass: 3000.0}
  - {id: L2, pos: [8.0, 0.0], mass: 3000.0}
  - {id: L3, pos: [12.0, 0.0], mass: 3000.0}
  - {id: L4, pos: [16.0, 0.0], mass: 3000.0}
  - {id: L5, pos: [20.0, 0.0], mass: 3000.0}
  - {id: L6, pos: [24.0, 0.0], support: [y]}
  - {id: U1, pos: [4.0, 4.0]}
  - {id: U2, pos: [8.0, 4.0]}
  - {id: U3, pos: [12.0, 4.0]}
  - {id: U4, pos: [16.0, 4.0]}
  - {id: U5, pos: [20.0, 4.0]}
rods:
  - {id: L0L1, nodes: [L0, L1], material: steel}
  - {id: L1L2, nodes: [L1, L2], material: steel}
  - {id: L2L3, nodes: [L2, L3], material: steel}
  - {id: L3L4, nodes: [L3, L4], material: steel}
  - {id: L4L5, nodes: [L4, L5], material: steel}
  - {id: L5L6, nodes: [L5, L6], material: steel}
  - {id: U1U2, nodes: [U1, U2], material: steel}
  - {id: U2U3, nodes: [U2, U3], material: steel}
  - {id: U3U4, nodes: [U3, U4], material: steel}
  - {id: U4U5, nodes: [U4, U5], material: steel}
  - {id: L0U1, nodes: [L0, U1], material: steel}
  - {id: U5L6, nodes: [U5, L6], material: steel}
  - {id: L1U1, nodes: [L1, U1], material: steel}
  - {id: L2U2, nodes: [L2, U2], material: steel}
  - {id: L3U3, nodes: [L3, U3], material: steel}
  - {id: L4U4, nodes: [L4, U4], material: steel}
  - {id: L5U5, nodes: [L5, U5], material: steel}
  - {id: U1L2, nodes: [U1, L2], material: steel}
  - {id: U2L3, nodes: [U2, L3], material: steel}
  - {id: U4L3, nodes: [U4, L3], material: steel}
  - {id: U5L4, nodes: [U5, L4], material: steel}
  - {id: L2U3, nodes: [L2, U3], material: steel}
  - {id: L4U3, nodes: [L4, U3], material: steel}
loads:
  - {node: L1, force: [0.0, -60.0e3], ramp: 1.0}
  - {node: L2, force: [0.0, -60.0e3], ramp: 1.0}
  - {node: L3, force: [0.0, -60.0e3], ramp: 1.0}
  - {node: L4, force: [0.0, -60.0e3], ramp: 1.0}
  - {node: L5, force: [0.0, -60.0e3], ramp: 1.0}
events:
  - {time: 3.0, remove: U2L3}
view: {scale: 60, force_unit: kN}
