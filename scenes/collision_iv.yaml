format: fpm-scene/1
name: Collision (iv)
description: >
  Paper Table 1, case iv: elastic, the resting particle 10,000 times heavier. Particle 1 (r = 0.1 m) moves at 5 m/s along +x towards
  particle 2 (r = 0.1 m) at rest 0.5 m away; head-on, Cr = 1.0.
simulation: {dt: auto, integrator: verlet, duration: 0.2}
particles:
  - {id: P1, pos: [-0.5, 0.0], vel: [5.0, 0.0], mass: 1, radius: 0.1}
  - {id: P2, pos: [0.0, 0.0], mass: 10000, radius: 0.1}
collisions: {restitution: 1.0}
