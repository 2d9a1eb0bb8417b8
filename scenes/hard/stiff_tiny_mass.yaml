format: fpm-scene/1
name: Very stiff rod, tiny mass
description: >
  EA = 1e12 N on a 1 m rod holding a 1 g particle: ω = √(k/m) = 3.2e7 rad/s, critical dt =
  2/ω = 6.3e-8 s. dt: auto must stay stable; a fixed dt just above the limit must be diagnosed.
simulation: {dt: auto, integrator: verlet, duration: 2.0e-5}
particles:
  - {id: A, pos: [0.0, 0.0], support: [x, y]}
  - {id: B, pos: [1.0, 0.0], mass: 1.0e-3, support: [y]}
rods:
  - {id: AB, nodes: [A, B], EA: 1.0e12}
loads:
  - {node: B, force: [1.0e3, 0.0]}
