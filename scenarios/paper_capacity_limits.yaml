# How much data can this mission offload at all? `aerocomm capacity` answers it.
#
# At the limit the node transmits at full power (100 W) for the whole horizon, so the
# limit always uses P_max * T = 100 W * 20 min = 120.00 kJ of transmit energy; what differs
# is where along the path that time is spent:
#   - at a fixed 65 km/h the trajectory is given: at most 55.97 MB (paper: ~56 MB);
#   - free to fly 30..100 km/h, the node rushes through the far parts of the path at
#     100 km/h and spends the time it saves crawling at 30 km/h over the access point,
#     where the channel is best: at most 78.14 MB (paper: 78 MB), 39.6% more.
# The data asked for here (78 MB) is just under the variable-speed limit, so `solve`
# succeeds with speeds 30..100 km/h and reports it infeasible at a fixed 65 km/h:
#   aerocomm solve scenarios/paper_capacity_limits.yaml
#   aerocomm solve scenarios/paper_capacity_limits.yaml --set nodes.U1.speed="65 km/h"
name: paper-capacity-limits
description: The paper's single node asked for 78 MB, just under its variable-speed limit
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
    speed: {min: 30 km/h, max: 100 km/h}
    data: 78 MB
# On 400 intervals the energy is 0.31 % above its grid limit (the free end speed:
# verification.grid_error_rel 3.1e-3), held to 0.5 % as in paper_single_node.yaml.
solver: {method: auto, intervals: 400, tolerance: 5e-3}
