format: fpm-scene/1
name: Transmission tower segment
description: >
  The top 12 m of a lattice transmission tower: four angle-section legs tapering from 4 m to 2 m,
  X-braced faces and plan bracing, two cross-arms carrying the conductors (15 kN down, 3 kN of
  wind each), an earth-wire peak, wind on the body. Pinned at the cut. Follow the conductor
  loads down the legs and see which face diagonals the wind puts in tension.
dimension: 3
simulation:
  dt: auto
  integrator: verlet
  duration: 6.0
  stop: equilibrium
  tolerance: 1.0e-7
gravity: [0, 0, -9.81]
materials:
  leg: {EA: 4.0e8, damping: 5.0e4, mass_per_length: 15.1}
  brace: {EA: 1.45e8, damping: 2.0e4, mass_per_length: 5.4}
  arm: {EA: 2.4e8, damping: 3.0e4, mass_per_length: 9.0}
particles:
  - {id: L0a, pos: [2.0, 2.0, 0.0], support: [x, y, z]}
  - {id: L0b, pos: [-2.0, 2.0, 0.0], support: [x, y, z]}
  - {id: L0c, pos: [-2.0, -2.0, 0.0], support: [x, y, z]}
  - {id: L0d, pos: [2.0, -2.0, 0.0], support: [x, y, z]}
  - {id: L1a, pos: [1.6667, 1.6667, 3.0]}
  - {id: L1b, pos: [-1.6667, 1.6667, 3.0]}
  - {id: L1c, pos: [-1.6667, -1.6667, 3.0]}
  - {id: L1d, pos: [1.6667, -1.6667, 3.0]}
  - {id: L2a, pos: [1.3333, 1.3333, 6.0]}
  - {id: L2b, pos: [-1.3333, 1.3333, 6.0]}
  - {id: L2c, pos: [-1.3333, -1.3333, 6.0]}
  - {id: L2d, pos: [1.3333, -1.3333, 6.0]}
  - {id: L3a, pos: [1.0, 1.0, 9.0]}
  - {id: L3b, pos: [-1.0, 1.0, 9.0]}
  - {id: L3c, pos: [-1.0, -1.0, 9.0]}
  - {id: L3d, pos: [1.0, -1.0, 9.0]}
  - {id: L4a, pos: [1.0, 1.0, 12.0]}
  - {id: L4b, pos: [-1.0, 1.0, 12.0]}
  - {id: L4c, pos: [-1.0, -1.0, 12.0]}
  - {id: L4d, pos: [1.0, -1.0, 12.0]}
  - {id: T1, pos: [4.0, 0.0, 12.0]}
  - {id: T2, pos: [-4.0, 0.0, 12.0]}
  - {id: E, pos: [0.0, 0.0, 14.0]}
rods:
  - {id: L0aL1a, nodes: [L0a, L1a], material: leg}
  - {id: L0bL1b, nodes: [L0b, L1b], material: leg}
  - {id: L0cL1c, nodes: [L0c, L1c], material: leg}
  - {id: L0dL1d, nodes: [L0d, L1d], material: leg}
  - {id: L1aL1b, nodes: [L1a, L1b], material: brace}
  - {id: L0aL1b, nodes: [L0a, L1b], material: brace}
  - {id: L0bL1a, nodes: [L0b, L1a], material: brace}
  - {id: L1bL1c, nodes: [L1b, L1c], material: brace}
  - {id: L0bL1c, nodes: [L0b, L1c], material: brace}
  - {id: L0cL1b, nodes: [L0c, L1b], material: brace}
  - {id: L1cL1d, nodes: [L1c, L1d], material: brace}
  - {id: L0cL1d, nodes: [L0c, L1d], material: brace}
  - {id: L0dL1c, nodes: [L0d, L1c], material: brace}
  - {id: L1dL1a, nodes: [L1d, L1a], material: brace}
  - {id: L0dL1a, nodes: [L0d, L1a], material: brace}
  - {id: L0aL1d, nodes: [L0a, L1d], material: brace}
  - {id: L1aL1c, nodes: [L1a, L1c], material: brace}
  - {id: L1aL2a, nodes: [L1a, L2a], material: leg}
  - {id: L1bL2b, nodes: [L1b, L2b], material: leg}
  - {id: L1cL2c, nodes: [L1c, L2c], material: leg}
  - {id: L1dL2d, nodes: [L1d, L2d], material: leg}
  - {id: L2aL2b, nodes: [L2a, L2b], material: brace}
  - {id: L1aL2b, nodes: [L1a, L2b], material: brace}
  - {id: L1bL2a, nodes: [L1b, L2a], material: brace}
  - {id: L2bL2c, nodes: [L2b, L2c], material: brace}
  - {id: L1bL2c, nodes: [L1b, L2c], material: brace}
  - {id: L1cL2b, nodes: [L1c, L2b], material: brace}
  - {id: L2cL2d, nodes: [L2c, L2d], material: brace}
  - {id: L1cL2d, nodes: [L1c, L2d], material: brace}
  - {id: L1dL2c, nodes: [L1d, L2c], material: brace}
  - {id: L2dL2a, nodes: [L2d, L2a], material: brace}
  - {id: L1dL2a, nodes: [L1d, L2a], material: brace}
  - {id: L1aL2d, nodes: [L1a, L2d], material: brace}
  - {id: L2aL2c, nodes: [L2a, L2c], material: brace}
  - {id: L2aL3a, nodes: [L2a, L3a], material: leg}
  - {id: L2bL3b, nodes: [L2b, L3b], material: leg}
  - {id: L2cL3c, nodes: [L2c, L3c], material: leg}
  - {id: L2dL3d, nodes: [L2d, L3d], material: leg}
  - {id: L3aL3b, nodes: [L3a, L3b], material: brace}
  - {id: L2aL3b, nodes: [L2a, L3b], material: brace}
  - {id: L2bL3a, nodes: [L2b, L3a], material: brace}
  - {id: L3bL3c, nodes: [L3b, L3c], material: brace}
  - {id: L2bL3c, nodes: [L2b, L3c], material: brace}
  - {id: L2cL3b, nodes: [L2c, L3b], material: brace}
  - {id: L3cL3d, nodes: [L3c, L3d], material: brace}
  - {id: L2cL3d, nodes: [L2c, L3d], material: brace}
  - {id: L2dL3c, nodes: [L2d, L3c], material: brace}
  - {id: L3dL3a, nodes: [L3d, L3a], material: brace}
  - {id: L2dL3a, nodes: [L2d, L3a], material: brace}
  - {id: L2aL3d, nodes: [L2a, L3d], material: brace}
  - {id: L3aL3c, nodes: [L3a, L3c], material: brace}
  - {id: L3aL4a, nodes: [L3a, L4a], material: leg}
  - {id: L3bL4b, nodes: [L3b, L4b], material: leg}
  - {id: L3cL4c, nodes: [L3c, L4c], material: leg}
  - {id: L3dL4d, nodes: [L3d, L4d], material: leg}
  - {id: L4aL4b, nodes: [L4a, L4b], material: brace}
  - {id: L3aL4b, nodes: [L3a, L4b], material: brace}
  - {id: L3bL4a, nodes: [L3b, L4a], material: brace}
  - {id: L4bL4c, nodes: [L4b, L4c], material: brace}
  - {id: L3bL4c, nodes: [L3b, L4c], material: brace}
  - {id: L3cL4b, nodes: [L3c, L4b], material: brace}
  - {id: L4cL4d, nodes: [L4c, L4d], material: brace}
  - {id: L3cL4d, nodes: [L3c, L4d], material: brace}
  - {id: L3dL4c, nodes: [L3d, L4c], material: brace}
  - {id: L4dL4a, nodes: [L4d, L4a], material: brace}
  - {id: L3dL4a, nodes: [L3d, L4a], material: brace}
  - {id: L3aL4d, nodes: [L3a, L4d], material: brace}
  - {id: L4aL4c, nodes: [L4a, L4c], material: brace}
  - {id: T1L4a, nodes: [T1, L4a], material: arm}
  - {id: T1L3a, nodes: [T1, L3a], material: arm}
  - {id: T1L4d, nodes: [T1, L4d], material: arm}
  - {id: T1L3d, nodes: [T1, L3d], material: arm}
  - {id: T2L4b, nodes: [T2, L4b], material: arm}
  - {id: T2L3b, nodes: [T2, L3b], material: arm}
  - {id: T2L4c, nodes: [T2, L4c], material: arm}
  - {id: T2L3c, nodes: [T2, L3c], material: arm}
  - {id: EL4a, nodes: [E, L4a], material: brace}
  - {id: EL4b, nodes: [E, L4b], material: brace}
  - {id: EL4c, nodes: [E, L4c], material: brace}
  - {id: EL4d, nodes: [E, L4d], material: brace}
loads:
  - {node: T1, force: [0.0, 3000.0, -15000], ramp: 1.0}
  - {node: T2, force: [0.0, 3000.0, -15000], ramp: 1.0}
  - {node: E, force: [0.0, 1000.0, -3000.0], ramp: 1.0}
  - {node: L2c, force: [0.0, 1600.0, 0.0], ramp: 1.0}
  - {node: L2d, force: [0.0, 1600.0, 0.0], ramp: 1.0}
  - {node: L4c, force: [0.0, 1600.0, 0.0], ramp: 1.0}
  - {node: L4d, force: [0.0, 1600.0, 0.0], ramp: 1.0}
view: {scale: 100, force_unit: kN, size: 640x720, camera: {azimuth: -70, elevation: 15}}
