format: fpm-scene/1
name: Fast small particles
description: >
  Two 1 g particles of radius 5 mm approach head-on at 50 m/s each, 1.013 m apart. At a naive
  dt = 1e-3 s each moves 5 cm (10 radii) per step and they pass through each other; dt: auto
  keeps v·dt ≤ 0.2·r, so they collide and exchange velocities (Cr = 1, equal masses).
simulation: {dt: auto, duration: 0.02}
particles:
  - {id: P1, pos: [-0.5, 0.0], vel: [50.0, 0.0], mass: 1.0e-3, radius: 0.005}
  - {id: P2, pos: [0.513, 0.0], vel: [-50.0, 0.0], mass: 1.0e-3, radius: 0.005}
collisions: {restitution: 1.0}
