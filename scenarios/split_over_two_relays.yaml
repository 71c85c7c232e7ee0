# One ground source splits its data over two UAV relays that share the access point's band.
# The source S (40 MB) stands 8 km from the AP. The relays R1 and R2 fly parallel tracks 1 km
# apart, 1 km up, over S and then the AP, at a fixed 60 km/h. Each relay receives on its own
# band; both send to the AP on its band, a two-user MAC. S's power splits over its two links.
# At fixed speeds the problem is convex: certified global optimum (transcription).
name: split-over-two-relays
description: A ground source splits its data over two UAV relays sharing the access point's band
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
  - {id: S, position: [-8 km, 0 m, 0 m], data: 40 MB}
  - {id: R1, path: {from: [-12 km, -500 m, 1 km], to: [8 km, -500 m, 1 km]}, speed: 60 km/h, data: 0 MB}
  - {id: R2, path: {from: [-12 km, 500 m, 1 km], to: [8 km, 500 m, 1 km]}, speed: 60 km/h, data: 0 MB}
links: [[S, R1], [S, R2], [R1, AP], [R2, AP]]
solver: {method: auto, intervals: 200}
