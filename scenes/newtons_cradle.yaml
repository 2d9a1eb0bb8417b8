format: fpm-scene/1
name: Newton's cradle
description: >
  Five 1 kg balls (r = 0.1 m, touching) hang on stiff 1 m rods; the first is released from 30°.
  Elastic contacts (Cr = 1) pass the momentum down the row: the last ball swings out.
simulation: {dt: auto, integrator: verlet, duration: 3.0}
gravity: [0, -9.81]
materials:
  string: {EA: 1.0e6, damping: 20.0}
particles:
  - {id: S1, pos: [0.0, 1.0], support: [x, y]}
  - {id: S2, pos: [0.2, 1.0], support: [x, y]}
  - {id: S3, pos: [0.4, 1.0], support: [x, y]}
  - {id: S4, pos: [0.6, 1.0], support: [x, y]}
  - {id: S5, pos: [0.8, 1.0], support: [x, y]}
  - {id: B1, pos: [-0.500000000000, 0.133974596216], mass: 1.0, radius: 0.1}
  - {id: B2, pos: [0.200000000000, 0.000000000000], mass: 1.0, radius: 0.1}
  - {id: B3, pos: [0.400000000000, 0.000000000000], mass: 1.0, radius: 0.1}
  - {id: B4, pos: [0.600000000000, 0.000000000000], mass: 1.0, radius: 0.1}
  - {id: B5, pos: [0.800000000000, 0.000000000000], mass: 1.0, radius: 0.1}
rods:
  - {id: R1, nodes: [S1, B1], material: string}
  - {id: R2, nodes: [S2, B2], material: string}
  - {id: R3, nodes: [S3, B3], material: string}
  - {id: R4, nodes: [S4, B4], material: string}
  - {id: R5, nodes: [S5, B5], material: string}
collisions: {restitution: 1.0}
view: {scale: 1, force_unit: N, labels: false}
