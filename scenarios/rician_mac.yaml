# The paper's two-node multiple-access channel (scenarios/paper_two_node_mac.yaml) under block
# Rician fading with K = 10 dB: every link is planned for the rate it carries with probability
# 99 %, its free-space gain times the 1 % quantile of the unit-mean Rician power, 0.2408
# (-6.18 dB; docs/model.md, Channels). Both nodes must be decoded, so a plan holds with
# probability at least 0.99^2 = 98 % where both send. At that gain the two nodes can offload at
# most 21.29 MB each (aerocomm capacity), so the paper's 25 MB each is infeasible here; this file
# asks for 15 MB each.
name: rician-mac
description: Two UAVs at a fixed 65 km/h share the access point's band under Rician fading, 1 % outage
horizon: 20 min
radio:
  noise_power: 1e-10 W
  bandwidth: 100 kHz
  antenna_gain: 1
  path_loss_exponent: 1.5
  fading: {rician_k: 10 dB, outage: 0.01}
node_defaults:
  mass: 3 kg
  max_power: 100 W
  buffer: 1 GB
  drag: {parasitic: 9.26e-4, induced: 2250}
  altitude: 1000 m
  speed: 65 km/h
  data: 15 MB
nodes:
  - {id: U1, lateral: 0 m}
  - {id: U2, lateral: 1000 m}
relaying: false
solver: {method: auto, intervals: 400}
