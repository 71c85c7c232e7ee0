# Closed loop on the paper's two-node multiple-access channel (Section V-B): U1 over the access
# point, U2 1 km aside, both at a fixed 65 km/h with 25 MB. Each link has its own gain error and
# shadowing. A fixed speed is the node's whole envelope, so a speed error would not move it: the
# world here has none (docs/simulation.md).
name: closed-loop-two-node-mac
description: The paper's two-node MAC flown closed loop through worlds that differ from its model
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
node_defaults:
  mass: 3 kg
  max_power: 100 W
  buffer: 1 GB
  drag: {parasitic: 9.26e-4, induced: 2250}
  altitude: 1000 m
  speed: 65 km/h
  data: 25 MB
nodes:
  - {id: U1, lateral: 0 m}
  - {id: U2, lateral: 1000 m}
relaying: false
solver: {method: auto, intervals: 400}
simulation:
  replan_every: 10 s              # the controller re-solves the rest of the mission this often
  runs: 20                        # Monte Carlo runs (a MAC replan is slower)
  seed: 1
  truth:                          # how the real world differs from the planning model
    gain_error: {std: 2 dB}       # one offset per link and run, normal in dB
    path_loss_exponent_error: {std: 0.03}
    shadowing: {std: 4 dB, correlation_distance: 500 m}   # log-normal, correlated along each link's path
  estimator: measured-gain        # the controller corrects its model by the gains it measured
  margin: 0.5                     # ... planning half a standard deviation of them below their mean
  measurement_noise: 1 dB         # each measured gain is off by this much (std), its own noise
