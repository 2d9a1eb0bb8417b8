format: fpm-scene/1
name: Space-frame roof on four columns
description: >
  A 10 m square double-layer grid (square on square offset, 1.5 m deep, 2.5 m modules) on four
  4 m columns, one diagonal brace in each side; roof load 1.5 kN/m² on the top joints and a
  4 kN wind push on the east edge. The top chords near the middle are in compression, the
  bottom chords in tension, the webs next to the columns carry the most.
dimension: 3
simulation:
  dt: auto
  integrator: verlet
  duration: 4.0
  stop: equilibrium
  tolerance: 1.0e-7
gravity: [0, 0, -9.81]
materials:
  chord: {EA: 2.9e8, damping: 3.0e4, mass_per_length: 11.0}
  web: {EA: 1.5e8, damping: 2.0e4, mass_per_length: 5.8}
  column: {EA: 1.2e9, damping: 8.0e4, mass_per_length: 45.0}
  brace: {EA: 2.0e8, damping: 2.0e4, mass_per_length: 8.0}
particles:
  - {id: T00, pos: [0.0, 0.0, 5.5]}
  - {id: T01, pos: [0.0, 2.5, 5.5]}
  - {id: T02, pos: [0.0, 5.0, 5.5]}
  - {id: T03, pos: [0.0, 7.5, 5.5]}
  - {id: T04, pos: [0.0, 10.0, 5.5]}
  - {id: T10, pos: [2.5, 0.0, 5.5]}
  - {id: T11, pos: [2.5, 2.5, 5.5]}
  - {id: T12, pos: [2.5, 5.0, 5.5]}
  - {id: T13, pos: [2.5, 7.5, 5.5]}
  - {id: T14, pos: [2.5, 10.0, 5.5]}
  - {id: T20, pos: [5.0, 0.0, 5.5]}
  - {id: T21, pos: [5.0, 2.5, 5.5]}
  - {id: T22, pos: [5.0, 5.0, 5.5]}
  - {id: T23, pos: [5.0, 7.5, 5.5]}
  - {id: T24, pos: [5.0, 10.0, 5.5]}
  - {id: T30, pos: [7.5, 0.0, 5.5]}
  - {id: T31, pos: [7.5, 2.5, 5.5]}
  - {id: T32, pos: [7.5, 5.0, 5.5]}
  - {id: T33, pos: [7.5, 7.5, 5.5]}
  - {id: T34, pos: [7.5, 10.0, 5.5]}
  - {id: T40, pos: [10.0, 0.0, 5.5]}
  - {id: T41, pos: [10.0, 2.5, 5.5]}
  - {id: T42, pos: [10.0, 5.0, 5.5]}
  - {id: T43, pos: [10.0, 7.5, 5.5]}
  - {id: T44, pos: [10.0, 10.0, 5.5]}
  - {id: B00, pos: [1.25, 1.25, 4.0]}
  - {id: B01, pos: [1.25, 3.75, 4.0]}
  - {id: B02, pos: [1.25, 6.25, 4.0]}
  - {id: B03, pos: [1.25, 8.75, 4.0]}
  - {id: B10, pos: [3.75, 1.25, 4.0]}
  - {id: B11, pos: [3.75, 3.75, 4.0]}
  - {id: B12, pos: [3.75, 6.25, 4.0]}
  - {id: B13, pos: [3.75, 8.75, 4.0]}
  - {id: B20, pos: [6.25, 1.25, 4.0]}
  - {id: B21, pos: [6.25, 3.75, 4.0]}
  - {id: B22, pos: [6.25, 6.25, 4.0]}
  - {id: B23, pos: [6.25, 8.75, 4.0]}
  - {id: B30, pos: [8.75, 1.25, 4.0]}
  - {id: B31, pos: [8.75, 3.75, 4.0]}
  - {id: B32, pos: [8.75, 6.25, 4.0]}
  - {id: B33, pos: [8.75, 8.75, 4.0]}
  - {id: F0, pos: [1.25, 1.25, 0.0], support: [x, y, z]}
  - {id: F1, pos: [8.75, 1.25, 0.0], support: [x, y, z]}
  - {id: F2, pos: [8.75, 8.75, 0.0], support: [x, y, z]}
  - {id: F3, pos: [1.25, 8.75, 0.0], support: [x, y, z]}
rods:
  - {id: T00T10, nodes: [T00, T10], material: chord}
  - {id: T00T01, nodes: [T00, T01], material: chord}
  - {id: T01T11, nodes: [T01, T11], material: chord}
  - {id: T01T02, nodes: [T01, T02], material: chord}
  - {id: T02T12, nodes: [T02, T12], material: chord}
  - {id: T02T03, nodes: [T02, T03], material: chord}
  - {id: T03T13, nodes: [T03, T13], material: chord}
  - {id: T03T04, nodes: [T03, T04], material: chord}
  - {id: T04T14, nodes: [T04, T14], material: chord}
  - {id: T10T20, nodes: [T10, T20], material: chord}
  - {id: T10T11, nodes: [T10, T11], material: chord}
  - {id: T11T21, nodes: [T11, T21], material: chord}
  - {id: T11T12, nodes: [T11, T12], material: chord}
  - {id: T12T22, nodes: [T12, T22], material: chord}
  - {id: T12T13, nodes: [T12, T13], material: chord}
  - {id: T13T23, nodes: [T13, T23], material: chord}
  - {id: T13T14, nodes: [T13, T14], material: chord}
  - {id: T14T24, nodes: [T14, T24], material: chord}
  - {id: T20T30, nodes: [T20, T30], material: chord}
  - {id: T20T21, nodes: [T20, T21], material: chord}
  - {id: T21T31, nodes: [T21, T31], material: chord}
  - {id: T21T22, nodes: [T21, T22], material: chord}
  - {id: T22T32, nodes: [T22, T32], material: chord}
  - {id: T22T23, nodes: [T22, T23], material: chord}
  - {id: T23T33, nodes: [T23, T33], material: chord}
  - {id: T23T24, nodes: [T23, T24], material: chord}
  - {id: T24T34, nodes: [T24, T34], material: chord}
  - {id: T30T40, nodes: [T30, T40], material: chord}
  - {id: T30T31, nodes: [T30, T31], material: chord}
  - {id: T31T41, nodes: [T31, T41], material: chord}
  - {id: T31T32, nodes: [T31, T32], material: chord}
  - {id: T32T42, nodes: [T32, T42], material: chord}
  - {id: T32T33, nodes: [T32, T33], material: chord}
  - {id: T33T43, nodes: [T33, T43], material: chord}
  - {id: T33T34, nodes: [T33, T34], material: chord}
  - {id: T34T44, nodes: [T34, T44], material: chord}
  - {id: T40T41, nodes: [T40, T41], material: chord}
  - {id: T41T42, nodes: [T41, T42], material: chord}
  - {id: T42T43, nodes: [T42, T43], material: chord}
  - {id: T43T44, nodes: [T43, T44], material: chord}
  - {id: B00B10, nodes: [B00, B10], material: chord}
  - {id: B00B01, nodes: [B00, B01], material: chord}
  - {id: B00T00, nodes: [B00, T00], material: web}
  - {id: B00T01, nodes: [B00, T01], material: web}
  - {id: B00T10, nodes: [B00, T10], material: web}
  - {id: B00T11, nodes: [B00, T11], material: web}
  - {id: B01B11, nodes: [B01, B11], material: chord}
  - {id: B01B02, nodes: [B01, B02], material: chord}
  - {id: B01T01, nodes: [B01, T01], material: web}
  - {id: B01T02, nodes: [B01, T02], material: web}
  - {id: B01T11, nodes: [B01, T11], material: web}
  - {id: B01T12, nodes: [B01, T12], material: web}
  - {id: B02B12, nodes: [B02, B12], material: chord}
  - {id: B02B03, nodes: [B02, B03], material: chord}
  - {id: B02T02, nodes: [B02, T02], material: web}
  - {id: B02T03, nodes: [B02, T03], material: web}
  - {id: B02T12, nodes: [B02, T12], material: web}
  - {id: B02T13, nodes: [B02, T13], material: web}
  - {id: B03B13, nodes: [B03, B13], material: chord}
  - {id: B03T03, nodes: [B03, T03], material: web}
  - {id: B03T04, nodes: [B03, T04], material: web}
  - {id: B03T13, nodes: [B03, T13], material: web}
  - {id: B03T14, nodes: [B03, T14], material: web}
  - {id: B10B20, nodes: [B10, B20], material: chord}
  - {id: B10B11, nodes: [B10, B11], material: chord}
  - {id: B10T10, nodes: [B10, T10], material: web}
  - {id: B10T11, nodes: [B10, T11], material: web}
  - {id: B10T20, nodes: [B10, T20], material: web}
  - {id: B10T21, nodes: [B10, T21], material: web}
  - {id: B11B21, nodes: [B11, B21], material: chord}
  - {id: B11B12, nodes: [B11, B12], material: chord}
  - {id: B11T11, nodes: [B11, T11], material: web}
  - {id: B11T12, nodes: [B11, T12], material: web}
  - {id: B11T21, nodes: [B11, T21], material: web}
  - {id: B11T22, nodes: [B11, T22], material: web}
  - {id: B12B22, nodes: [B12, B22], material: chord}
  - {id: B12B13, nodes: [B12, B13], material: chord}
  - {id: B12T12, nodes: [B12, T12], material: web}
  - {id: B12T13, nodes: [B12, T13], material: web}
  - {id: B12T22, nodes: [B12, T22], material: web}
  - {id: B12T23, nodes: [B12, T23], material: web}
  - {id: B13B23, nodes: [B13, B23], material: chord}
  - {id: B13T13, nodes: [B13, T13], material: web}
  - {id: B13T14, nodes: [B13, T14], material: web}
  - {id: B13T23, nodes: [B13, T23], material: web}
  - {id: B13T24, nodes: [B13, T24], material: web}
  - {id: B20B30, nodes: [B20, B30], material: chord}
  - {id: B20B21, nodes: [B20, B21], material: chord}
  - {id: B20T20, nodes: [B20, T20], material: web}
  - {id: B20T21, nodes: [B20, T21], material: web}
  - {id: B20T30, nodes: [B20, T30], material: web}
  - {id: B20T31, nodes: [B20, T31], material: web}
  - {id: B21B31, nodes: [B21, B31], material: chord}
  - {id: B21B22, nodes: [B21, B22], material: chord}
  - {id: B21T21, nodes: [B21, T21], material: web}
  - {id: B21T22, nodes: [B21, T22], material: web}
  - {id: B21T31, nodes: [B21, T31], material: web}
  - {id: B21T32, nodes: [B21, T32], material: web}
  - {id: B22B32, nodes: [B22, B32], material: chord}
  - {id: B22B23, nodes: [B22, B23], material: chord}
  - {id: B22T22, nodes: [B22, T22], material: web}
  - {id: B22T23, nodes: [B22, T23], material: web}
  - {id: B22T32, nodes: [B22, T32], material: web}
  - {id: B22T33, nodes: [B22, T33], material: web}
  - {id: B23B33, nodes: [B23, B33], material: chord}
  - {id: B23T23, nodes: [B23, T23], material: web}
  - {id: B23T24, nodes: [B23, T24], material: web}
  - {id: B23T33, nodes: [B23, T33], material: web}
  - {id: B23T34, nodes: [B23, T34], material: web}
  - {id: B30B31, nodes: [B30, B31], material: chord}
  - {id: B30T30, nodes: [B30, T30], material: web}
  - {id: B30T31, nodes: [B30, T31], material: web}
  - {id: B30T40, nodes: [B30, T40], material: web}
  - {id: B30T41, nodes: [B30, T41], material: web}
  - {id: B31B32, nodes: [B31, B32], material: chord}
  - {id: B31T31, nodes: [B31, T31], material: web}
  - {id: B31T32, nodes: [B31, T32], material: web}
  - {id: B31T41, nodes: [B31, T41], material: web}
  - {id: B31T42, nodes: [B31, T42], material: web}
  - {id: B32B33, nodes: [B32, B33], material: chord}
  - {id: B32T32, nodes: [B32, T32], material: web}
  - {id: B32T33, nodes: [B32, T33], material: web}
  - {id: B32T42, nodes: [B32, T42], material: web}
  - {id: B32T43, nodes: [B32, T43], material: web}
  - {id: B33T33, nodes: [B33, T33], material: web}
  - {id: B33T34, nodes: [B33, T34], material: web}
  - {id: B33T43, nodes: [B33, T43], material: web}
  - {id: B33T44, nodes: [B33, T44], material: web}
  - {id: F0B00, nodes: [F0, B00], material: column}
  - {id: F0B30, nodes: [F0, B30], material: brace}
  - {id: F1B30, nodes: [F1, B30], material: column}
  - {id: F1B33, nodes: [F1, B33], material: brace}
  - {id: F2B33, nodes: [F2, B33], material: column}
  - {id: F2B03, nodes: [F2, B03], material: brace}
  - {id: F3B03, nodes: [F3, B03], material: column}
  - {id: F3B00, nodes: [F3, B00], material: brace}
loads:
  - {node: T00, force: [0.0, 0.0, -2343.8], ramp: 1.0}
  - {node: T01, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T02, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T03, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T04, force: [0.0, 0.0, -2343.8], ramp: 1.0}
  - {node: T10, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T11, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T12, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T13, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T14, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T20, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T21, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T22, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T23, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T24, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T30, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T31, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T32, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T33, force: [0.0, 0.0, -9375.0], ramp: 1.0}
  - {node: T34, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T40, force: [0.0, 0.0, -2343.8], ramp: 1.0}
  - {node: T41, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T42, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T43, force: [0.0, 0.0, -4687.5], ramp: 1.0}
  - {node: T44, force: [0.0, 0.0, -2343.8], ramp: 1.0}
  - {node: T42, force: [4000.0, 0.0, 0.0], ramp: 1.0}
view: {scale: 200, force_unit: kN, size: 800x600, camera: {azimuth: -55, elevation: 22}}
