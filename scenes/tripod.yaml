format: fpm-scene/1
name: Tripod
description: >
  Shear legs lifting a load: three steel tubes from pinned feet on a 1.5 m circle to an apex
  3 m up, 20 kN hanging from the apex and a 2 kN sideways pull. Statically determinate in
  space (m + r - 3j = 3 + 9 - 12 = 0): the joint's equilibrium alone gives the leg forces.
dimension: 3
simulation:
  dt: auto
  integrator: verlet
  duration: 3.0
  stop: equilibrium
  tolerance: 1.0e-7
gravity: [0, 0, -9.81]
materials:
  tube: {EA: 1.54e8, damping: 2.0e3, mass_per_length: 5.75}
particles:
  - {id: A, pos: [1.5, 0.0, 0.0], support: [x, y, z]}
  - {id: B, pos: [-0.75, 1.299, 0.0], support: [x, y, z]}
  - {id: C, pos: [-0.75, -1.299, 0.0], support: [x, y, z]}
  - {id: D, pos: [0.0, 0.0, 3.0], mass: 5.0}
rods:
  - {id: AD, nodes: [A, D], material: tube}
  - {id: BD, nodes: [B, D], material: tube}
  - {id: CD, nodes: [C, D], material: tube}
loads:
  - {node: D, force: [2.0e3, 0.0, -20.0e3], ramp: 1.0}
view: {scale: 300, force_unit: kN, camera: {azimuth: 60, elevation: 20}}
