format: fpm-scene/1
name: Pratt truss, a vehicle crossing
description: >
  The four-panel Pratt truss bridge of pratt_bridge.yaml (16 m span, 4 m deep, pinned at the
  left, roller at the right) with a 100 kN vehicle driving across the deck L0 to L4 at 4 m/s,
  shared between the two panel points of the deck panel it is on (a simply supported
  stringer). The member forces follow the influence lines: the top chord is always in
  compression, the diagonal U1L2 changes sign as the vehicle passes L1-L2.
simulation:
  dt: auto
  integrator: verlet
  duration: 5.0
materials:
  steel: {EA: 2.0e9, damping: 1.0e5, mass_per_length: 78.5}
particles:
  - {id: L0, pos: [0.0, 0.0], support: [x, y]}
  - {id: L1, pos: [4.0, 0.0]}
  - {id: L2, pos: [8.0, 0.0]}
  - {id: L3, pos: [12.0, 0.0]}
  - {id: L4, pos: [16.0, 0.0], support: [y]}
  - {id: U1, pos: [4.0, 4.0]}
  - {id: U2, pos: [8.0, 4.0]}
  - {id: U3, pos: [12.0, 4.0]}
rods:
  - {id: L0L1, nodes: [L0, L1], material: steel}
  - {id: L1L2, nodes: [L1, L2], material: steel}
  - {id: L2L3, nodes: [L2, L3], material: steel}
  - {id: L3L4, nodes: [L3, L4], material: steel}
  - {id: U1U2, nodes: [U1, U2], material: steel}
  - {id: U2U3, nodes: [U2, U3], material: steel}
  - {id: L0U1, nodes: [L0, U1], material: steel}
  - {id: U3L4, nodes: [U3, L4], material: steel}
  - {id: L1U1, nodes: [L1, U1], material: steel}
  - {id: L2U2, nodes: [L2, U2], material: steel}
  - {id: L3U3, nodes: [L3, U3], material: steel}
  - {id: U1L2, nodes: [U1, L2], material: steel}
  - {id: U3L2, nodes: [U3, L2], material: steel}
loads:
  - {moving: {path: [L0, L1, L2, L3, L4], speed: 4.0, start: 0.5}, force: [0.0, -100.0e3]}
history:
  every: 20
  probes:
    - {rod: U1U2, quantity: force}
    - {rod: U1L2, quantity: force}
    - {rod: L1U1, quantity: force}
    - {rod: L1L2, quantity: force}
view: {scale: 200, force_unit: kN, frames: 100}
