format: fpm-scene/1
name: Guyed mast in the wind
description: >
  A 20 m mast pinned at its foot, held at mid-height and at the top by pretensioned guys (cables,
  tension only) anchored 15 m to each side. The wind load rises over 2 s: the windward guys
  (left) pull harder, the leeward ones (right) lose their pretension and go slack (drawn dashed);
  the mast still stands, held by cables that can only pull. At t = 3 s the upper windward guy
  G1M2 snaps: the slack leeward guy cannot push, the top is a mechanism, and the mast folds over
  (status collapsed). fpm check names what the mast relies on.
simulation:
  dt: auto
  integrator: verlet
  duration: 4.5
materials:
  mast: {EA: 2.0e9, damping: 4.0e4, mass_per_length: 100.0}
  guy: {EA: 5.0e7, damping: 4.0e3, mass_per_length: 3.0, tension_only: true}
particles:
  - {id: M0, pos: [0.0, 0.0], support: [x, y]}
  - {id: M1, pos: [0.0, 10.0]}
  - {id: M2, pos: [0.0, 20.0]}
  - {id: G1, pos: [-15.0, 0.0], support: [x, y]}
  - {id: G2, pos: [15.0, 0.0], support: [x, y]}
rods:
  - {id: M0M1, nodes: [M0, M1], material: mast}
  - {id: M1M2, nodes: [M1, M2], material: mast}
  # rest lengths 0.05% short of the spans: about 25 kN of pretension in every guy
  - {id: G1M1, nodes: [G1, M1], material: guy, rest_length: 18.018742}
  - {id: G2M1, nodes: [G2, M1], material: guy, rest_length: 18.018742}
  - {id: G1M2, nodes: [G1, M2], material: guy, rest_length: 24.9875}
  - {id: G2M2, nodes: [G2, M2], material: guy, rest_length: 24.9875}
loads:
  - {node: M1, force: [30.0e3, 0.0], ramp: 2.0}
  - {node: M2, force: [30.0e3, 0.0], ramp: 2.0}
events:
  - {time: 3.0, remove: G1M2}
view: {scale: 1, force_unit: kN}
