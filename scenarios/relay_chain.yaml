# A relay chain: U3 -> U2 -> U1 -> AP, and no other link.
# Three UAVs fly parallel tracks 1 km up at a fixed 65 km/h, 1.5, 3 and 4.5 km to the side of
# the access point. Only U1 reaches the AP; U3's 10 MB and U2's 5 MB travel hop by hop, each
# hop on the receiver's own band, decode-and-forward. Convex at fixed speeds: certified global.
name: relay-chain
description: Three UAVs in a chain, each relaying for the one behind it
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
node_defaults:
  mass: 3 kg
  max_power: 100 W
  buffer: 1 GB
  drag: {parasitic: 9.26e-4, induced: 2250}
  altitude: 1000 m
  speed: 65 km/h
nodes:
  - {id: U1, lateral: 1500 m, data: 0 MB}
  - {id: U2, lateral: 3000 m, data: 5 MB}
  - {id: U3, lateral: 4500 m, data: 10 MB}
links: [[U3, U2], [U2, U1], [U1, AP]]
solver: {method: auto, intervals: 200}
