format: fpm-scene/1
name: Box of 1,000 discs
description: >
  1,000 discs (r = 0.1 m, 1 kg) with random velocities (σ = 1 m/s) in a 10 m box; elastic
  contacts and walls (Cr = 1), no gravity: kinetic energy is conserved. Data in disc_box_1000.npz
  (python -m tools.scene_gen disc-box scenes/disc_box_1000.npz --n 1000).
simulation: {dt: auto, integrator: verlet, duration: 10.0}
arrays: disc_box_1000.npz
collisions: {restitution: 1.0}
walls: {box: [-5.0, -5.0, 5.0, 5.0], restitution: 1.0}
view: {scale: 1}
