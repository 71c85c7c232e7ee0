# Decode-and-forward relaying: a far node offloads through a near one.
# U1 flies 1500 m to the side of the access point, U2 3000 m to the side, both at 1000 m
# altitude and a fixed 65 km/h, side by side. U2's direct link to the AP is 3.2 km long at
# best; through U1 it is two hops of 1.5 km and 1.8 km, and with a path loss exponent of
# 1.5 (gain ~ d^-3) two short hops cost far less transmit energy than one long one.
# Each receiver (AP, U1, U2) has its own 100 kHz band, so U1 can receive from U2 while it
# sends to the AP. Compare: aerocomm solve scenarios/relay_far_node.yaml --set relaying=false
name: relay-far-node
description: A far UAV relays its data through a nearer one to the access point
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
  - {id: U1, lateral: 1500 m, data: 5 MB}
  - {id: U2, lateral: 3000 m, data: 10 MB}
relaying: true
solver: {method: auto, intervals: 200}
