# The paper's single node held at a constant 65 km/h (Section V-A, "fixed speed").
# At a fixed speed the trajectory is given, and the energy-optimal power is
# water-filling. At 65 km/h at most 55.97 MB can be offloaded in 20 min (full power,
# 120.00 kJ), so the paper's 75 MB is infeasible here; this file asks for 50 MB.
name: paper-single-node-fixed-speed
description: The paper's single node at a fixed 65 km/h with 50 MB
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
node_defaults:
  mass: 3 kg
  max_power: 100 W
  buffer: 1 GB
  drag: {parasitic: 9.26e-4, induced: 2250}
nodes:
  - id: U1
    altitude: 1000 m
    speed: 65 km/h                          # a single value: fixed speed
    data: 50 MB
solver: {method: auto, intervals: 400}
