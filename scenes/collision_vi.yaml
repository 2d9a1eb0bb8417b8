format: fpm-scene/1
name: Collision (vi)
description: >
  Paper Table 2, case vi: a non-head-on elastic collision of equal masses (1 kg, r = 0.1 m).
  Particle 1 moves at 5 m/s along +x with its centre 0.100087668 m = (r1 + r2)·sin(0.524105) below
  particle 2's, so the line of centres at the instant of contact makes 0.524105 rad with the
  motion (the paper prints 0.524; its printed velocities need 0.52410 ± 0.00001 rad).
simulation: {dt: auto, integrator: verlet, duration: 0.2}
particles:
  - {id: P1, pos: [-0.5, -0.100087667821], vel: [5.0, 0.0], mass: 1, radius: 0.1}
  - {id: P2, pos: [0.0, 0.0], mass: 1, radius: 0.1}
collisions: {restitution: 1.0}
