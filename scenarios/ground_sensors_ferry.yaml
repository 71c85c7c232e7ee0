# A data ferry: a UAV collects the data of two ground sensors and carries it to the access point.
# The sensors S1 and S2 stand 1 km apart on the ground, 19.2 km and 18.2 km from the AP; neither
# reaches the AP itself (only the links below exist). The relay R starts 1 km above S1 and flies
# straight to 1 km above the AP, free to vary its speed between 12 and 27.78 m/s. Its buffer
# holds 15 MB, less than the 20 MB the sensors hold: it must forward while it still collects.
# One moving node among static ones is convex in its position domain: certified global optimum.
name: ground-sensors-ferry
description: A UAV relay collects two ground sensors' data and ferries it to the access point
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
access_points:
  - {id: AP, position: [0 m, 0 m, 0 m]}
node_defaults:
  mass: 3 kg
  max_power: 100 W
  buffer: 1 GB
  drag: {parasitic: 9.26e-4, induced: 2250}
nodes:
  - {id: S1, position: [-19.2 km, 0 m, 0 m], data: 10 MB}
  - {id: S2, position: [-18.2 km, 0 m, 0 m], data: 10 MB}
  - id: R
    path: {from: [-19.2 km, 0 m, 1 km], to: [0 m, 0 m, 1 km]}
    speed: {min: 12 m/s, max: 27.78 m/s}
    initial_speed: 16 m/s
    data: 0 MB
    buffer: 15 MB
links: [[S1, R], [S2, R], [R, AP]]
solver: {method: auto, intervals: 400}
