format: fpm-scene/1
name: Von Mises arch (snap-through)
description: >
  The two-bar shallow arch: half-span a = 1 m, rise h = 0.1 m, EA = 1e6 N, a 1 kg apex held
  against sideways motion. With engineering strain the limit load is P = 2·EA·u*(1/L* − 1/L0),
  L* = (a² L0)^(1/3), u* = √(L*² − a²): 381.09 N. The load is ramped slowly to 600 N: the apex
  snaps through to the inverted branch and settles there, without blow-up.
simulation: {dt: auto, integrator: verlet, duration: 70.0}
materials:
  bar: {EA: 1.0e6, damping: 4000.0}
particles:
  - {id: A, pos: [-1.0, 0.0], support: [x, y]}
  - {id: B, pos: [1.0, 0.0], support: [x, y]}
  - {id: C, pos: [0.0, 0.1], mass: 1.0, support: [x]}
rods:
  - {id: AC, nodes: [A, C], material: bar}
  - {id: BC, nodes: [B, C], material: bar}
loads:
  - {node: C, force: [0.0, -600.0], ramp: 60.0}
history:
  every: 100
  probes: [{node: C, quantity: displacement}, {node: C, quantity: velocity}]
view: {scale: 1, force_unit: N}
