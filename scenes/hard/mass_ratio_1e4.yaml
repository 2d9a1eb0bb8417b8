format: fpm-scene/1
name: Mass ratio 1e4
description: >
  A 1 kg particle at 5 m/s hits a resting 10,000 kg particle head-on (Cr = 1): eqs. 8–9 give
  −4.9990 m/s and +0.0010 m/s; momentum and energy must hold to round-off.
simulation: {dt: auto, duration: 0.2}
particles:
  - {id: P1, pos: [-0.5, 0.0], vel: [5.0, 0.0], mass: 1.0, radius: 0.1}
  - {id: P2, pos: [0.0, 0.0], mass: 1.0e4, radius: 0.1}
collisions: {restitution: 1.0}
