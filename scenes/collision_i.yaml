format: fpm-scene/1
name: Collision (i)
description: >
  Paper Table 1, case i: perfectly plastic collision, equal masses. Particle 1 (r = 0.1 m) moves at 5 m/s along +x towards
  particle 2 (r = 0.1 m) at rest 0.5 m away; head-on, Cr = 0.0.
simulation: {dt: auto, integrator: verlet, duration: 0.2}
particles:
  - {id: P1, pos: [-0.5, 0.0], vel: [5.0, 0.0], mass: 1, radius: 0.1}
  - {id: P2, pos: [0.0, 0.0], mass: 1, radius: 0.1}
collisions: {restitution: 0.0}
