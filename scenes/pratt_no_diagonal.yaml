format: fpm-scene/1
name: Pratt truss without a diagonal
description: >
  The four-panel Pratt truss of pratt_bridge.yaml with the diagonal U3L2 left out: m + r − 2j =
  12 + 3 − 16 = −1, and the panel L2-L3-U3-U2 can rack (fpm check names it). Under its loads the
  run shows what a missing diagonal means.
simulation:
  dt: auto
  integrator: verlet
  duration: 3.0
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
loads:
  - {node: L1, force: [0.0, -10.0e3]}
  - {node: L2, force: [0.0, -15.0e3]}
  - {node: L3, force: [0.0, -10.0e3]}
  - {node: U3, force: [4.0e3, 0.0]}
view: {scale: 200, force_unit: kN}
