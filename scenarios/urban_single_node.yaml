# The paper's single node (scenarios/paper_single_node.yaml) over an urban air-to-ground channel:
# Al-Hourani, Kandeepan and Lardner's probabilistic line of sight (IEEE WCL 2014) at 2 GHz in
# place of free space with alpha = 1.5 (docs/model.md, Channels). The mean path loss is the
# free-space loss plus 1 dB with a line of sight and 20 dB without, weighted by the probability
# of one at the link's elevation: 90 % overhead, 4 % at the ends of the path (5.3 degrees), so the
# gain falls from 1.1e-10 above the access point to 1.5e-14 at the ends, against the paper's
# 1e-9 and 7.8e-13. The noise is -90 dBm (1e-12 W) for 100 kHz, the paper's -70 dBm less 20 dB,
# which keeps the SNR overhead about the paper's: free to vary its speed the node can offload at
# most 104.38 MB, at a fixed 65 km/h 71.55 MB, so the paper's 75 MB needs the free speed.
name: urban-single-node
description: The paper's single node over an urban probabilistic line-of-sight channel at 2 GHz
horizon: 20 min
radio:
  noise_power: 1e-12 W                 # -90 dBm
  bandwidth: 100 kHz
  antenna_gain: 1
  channel: {model: probabilistic-los, environment: urban, carrier_frequency: 2 GHz}
access_point: {position: [0 m, 0 m, 0 m]}
node_defaults:
  mass: 3 kg
  max_power: 100 W
  buffer: 1 GB
  drag: {parasitic: 9.26e-4, induced: 2250}
nodes:
  - id: U1
    altitude: 1000 m
    lateral: 0 m
    speed: {min: 30 km/h, max: 100 km/h}
    initial_speed: 65 km/h
    data: 75 MB
relaying: false
solver: {method: auto, intervals: 400, tolerance: 5e-3}
