format: fpm-scene/1
name: Fast load on a bridge
description: >
  A six-panel Pratt truss footbridge-cum-road bridge, 30 m span, 3 m deep, with a heavy deck
  (15 t at each deck node) and a soft structure: its first period is about 0.9 s, of the order
  of a crossing. A 200 kN vehicle load crosses the deck at 30 m/s (108 km/h): the truss has no
  time to follow the load quasi-statically, and its rods overshoot the influence line. Compare
  with fpm influence … --speeds 5,15,30,45,60 (the amplification against speed).
simulation:
  dt: auto
  integrator: verlet
  duration: 2.5
materials:
  steel: {EA: 5.0e8, damping: 5.0e5, mass_per_length: 60.0}
particles:
  - {id: L0, pos: [0.0, 0.0], support: [x, y]}
  - {id: L1, pos: [5.0, 0.0], mass: 15000.0}
  - {id: L2, pos: [10.0, 0.0], mass: 15000.0}
  - {id: L3, pos: [15.0, 0.0], mass: 15000.0}
  - {id: L4, pos: [20.0, 0.0], mass: 15000.0}
  - {id: L5, pos: [25.0, 0.0], mass: 15000.0}
  - {id: L6, pos: [30.0, 0.0], support: [y]}
  - {id: U1, pos: [5.0, 3.0]}
  - {id: U2, pos: [10.0, 3.0]}
  - {id: U3, pos: [15.0, 3.0]}
  - {id: U4, pos: [20.0, 3.0]}
  - {id: U5, pos: [25.0, 3.0]}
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
loads:
  - {moving: {path: [L0, L1, L2, L3, L4, L5, L6], speed: 30.0, start: 0.2}, force: [0.0, -200.0e3]}
history:
  every: 50
  probes: [{node: L3, quantity: displacement}, {rod: U2L3, quantity: force}, {rod: L2L3, quantity: force}]
view: {scale: 15, force_unit: kN}
