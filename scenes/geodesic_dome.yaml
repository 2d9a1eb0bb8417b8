format: fpm-scene/1
name: Geodesic dome under drifted snow
description: >
  A 12 m geodesic dome (frequency-2 icosahedral hemisphere, 55 steel tubes 33.7 x 2.0, yield
  47 kN) pinned on its ten base joints, under drifted snow: none on the windward third, up to
  2.5 times the 2 kN/m² mean on the lee side. One lee-side member, N303-N406, was built from a
  lighter tube (yield 21.9 kN): it yields at 90% of the snow load, the only one that does;
  its neighbours take the rest (statically indeterminate to degree 7).
dimension: 3
simulation:
  dt: auto
  integrator: verlet
  duration: 6.0
  stop: equilibrium
  tolerance: 1.0e-7
gravity: [0, 0, -9.81]
materials:
  tube: {EA: 4.2e7, yield_tension: 4.7e4, yield_compression: 4.7e4, damping: 1.5e4, mass_per_length: 1.56}
  thin: {EA: 2.54e7, yield_tension: 21900, yield_compression: 21900, damping: 1.0e4, mass_per_length: 0.95}
particles:
  - {id: TOP, pos: [0.0, 0.0, 6.0]}
  - {id: N101, pos: [-1.1961, -2.9188, 5.1039]}
  - {id: N102, pos: [2.4064, -2.0395, 5.1039]}
  - {id: N103, pos: [2.6833, 1.6584, 5.1039]}
  - {id: N104, pos: [-0.748, 3.0644, 5.1039]}
  - {id: N105, pos: [-3.1456, 0.2356, 5.1039]}
  - {id: N201, pos: [-4.3416, -2.6833, 3.1544]}
  - {id: N202, pos: [1.2103, -4.9583, 3.1544]}
  - {id: N203, pos: [5.0897, -0.3811, 3.1544]}
  - {id: N204, pos: [1.9353, 4.7228, 3.1544]}
  - {id: N205, pos: [-3.8936, 3.3, 3.1544]}
  - {id: N301, pos: [-2.0349, -4.9658, 2.6833]}
  - {id: N302, pos: [4.094, -3.4698, 2.6833]}
  - {id: N303, pos: [4.5651, 2.8214, 2.6833]}
  - {id: N304, pos: [-1.2726, 5.2135, 2.6833]}
  - {id: N305, pos: [-5.3516, 0.4007, 2.6833]}
  - {id: N401, pos: [-5.8289, -1.4228, 0.0], support: [x, y, z]}
  - {id: N402, pos: [-3.8793, -4.5772, 0.0], support: [x, y, z]}
  - {id: N403, pos: [-0.448, -5.9832, 0.0], support: [x, y, z]}
  - {id: N404, pos: [3.1544, -5.1039, 0.0], support: [x, y, z]}
  - {id: N405, pos: [5.552, -2.275, 0.0], support: [x, y, z]}
  - {id: N406, pos: [5.8289, 1.4228, 0.0], support: [x, y, z]}
  - {id: N407, pos: [3.8793, 4.5772, 0.0], support: [x, y, z]}
  - {id: N408, pos: [0.448, 5.9832, 0.0], support: [x, y, z]}
  - {id: N409, pos: [-3.1544, 5.1039, 0.0], support: [x, y, z]}
  - {id: N410, pos: [-5.552, 2.275, 0.0], support: [x, y, z]}
rods:
  - {id: N101-N102, nodes: [N101, N102], material: tube}
  - {id: N101-N105, nodes: [N101, N105], material: tube}
  - {id: N101-N201, nodes: [N101, N201], material: tube}
  - {id: N101-N202, nodes: [N101, N202], material: tube}
  - {id: N101-N301, nodes: [N101, N301], material: tube}
  - {id: N101-TOP, nodes: [N101, TOP], material: tube}
  - {id: N102-N103, nodes: [N102, N103], material: tube}
  - {id: N102-N203, nodes: [N102, N203], material: tube}
  - {id: N102-N302, nodes: [N102, N302], material: tube}
  - {id: N102-TOP, nodes: [N102, TOP], material: tube}
  - {id: N103-N104, nodes: [N103, N104], material: tube}
  - {id: N103-N204, nodes: [N103, N204], material: tube}
  - {id: N103-N303, nodes: [N103, N303], material: tube}
  - {id: N104-N105, nodes: [N104, N105], material: tube}
  - {id: N104-N205, nodes: [N104, N205], material: tube}
  - {id: N104-N304, nodes: [N104, N304], material: tube}
  - {id: N105-N201, nodes: [N105, N201], material: tube}
  - {id: N105-N305, nodes: [N105, N305], material: tube}
  - {id: N201-N401, nodes: [N201, N401], material: tube}
  - {id: N201-N402, nodes: [N201, N402], material: tube}
  - {id: N202-N102, nodes: [N202, N102], material: tube}
  - {id: N202-N301, nodes: [N202, N301], material: tube}
  - {id: N202-N302, nodes: [N202, N302], material: tube}
  - {id: N202-N403, nodes: [N202, N403], material: tube}
  - {id: N202-N404, nodes: [N202, N404], material: tube}
  - {id: N203-N103, nodes: [N203, N103], material: tube}
  - {id: N203-N303, nodes: [N203, N303], material: tube}
  - {id: N203-N405, nodes: [N203, N405], material: tube}
  - {id: N203-N406, nodes: [N203, N406], material: tube}
  - {id: N204-N104, nodes: [N204, N104], material: tube}
  - {id: N204-N304, nodes: [N204, N304], material: tube}
  - {id: N204-N407, nodes: [N204, N407], material: tube}
  - {id: N204-N408, nodes: [N204, N408], material: tube}
  - {id: N205-N105, nodes: [N205, N105], material: tube}
  - {id: N205-N305, nodes: [N205, N305], material: tube}
  - {id: N205-N409, nodes: [N205, N409], material: tube}
  - {id: N205-N410, nodes: [N205, N410], material: tube}
  - {id: N301-N201, nodes: [N301, N201], material: tube}
  - {id: N301-N402, nodes: [N301, N402], material: tube}
  - {id: N301-N403, nodes: [N301, N403], material: tube}
  - {id: N302-N203, nodes: [N302, N203], material: tube}
  - {id: N302-N404, nodes: [N302, N404], material: tube}
  - {id: N302-N405, nodes: [N302, N405], material: tube}
  - {id: N303-N204, nodes: [N303, N204], material: tube}
  - {id: N303-N406, nodes: [N303, N406], material: thin}
  - {id: N303-N407, nodes: [N303, N407], material: tube}
  - {id: N304-N205, nodes: [N304, N205], material: tube}
  - {id: N304-N408, nodes: [N304, N408], material: tube}
  - {id: N304-N409, nodes: [N304, N409], material: tube}
  - {id: N305-N201, nodes: [N305, N201], material: tube}
  - {id: N305-N401, nodes: [N305, N401], material: tube}
  - {id: N305-N410, nodes: [N305, N410], material: tube}
  - {id: TOP-N103, nodes: [TOP, N103], material: tube}
  - {id: TOP-N104, nodes: [TOP, N104], material: tube}
  - {id: TOP-N105, nodes: [TOP, N105], material: tube}
loads:
  - {node: TOP, force: [0.0, 0.0, -14140], ramp: 2.0}
  - {node: N101, force: [0.0, 0.0, -3930.0], ramp: 2.0}
  - {node: N102, force: [0.0, 0.0, -15250], ramp: 2.0}
  - {node: N103, force: [0.0, 0.0, -25030], ramp: 2.0}
  - {node: N104, force: [0.0, 0.0, -19760], ramp: 2.0}
  - {node: N105, force: [0.0, 0.0, -6720.0], ramp: 2.0}
  - {node: N202, force: [0.0, 0.0, -5040.0], ramp: 2.0}
  - {node: N203, force: [0.0, 0.0, -26140], ramp: 2.0}
  - {node: N204, force: [0.0, 0.0, -30650], ramp: 2.0}
  - {node: N205, force: [0.0, 0.0, -12340], ramp: 2.0}
  - {node: N302, force: [0.0, 0.0, -16030], ramp: 2.0}
  - {node: N303, force: [0.0, 0.0, -32670], ramp: 2.0}
  - {node: N304, force: [0.0, 0.0, -23700], ramp: 2.0}
  - {node: N305, force: [0.0, 0.0, -1520.0], ramp: 2.0}
view: {scale: 60, force_unit: kN, size: 800x560, camera: {azimuth: 0, elevation: 25, orbit: 45}}
