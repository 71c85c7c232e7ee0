# Closed loop on the paper's single-node case (Faqir, Kerrigan, Gunduz, CDC 2017, Section V-A):
# the plan assumes the channel exactly, the world is off by a few dB and shadowed in places.
# `aerocomm simulate` flies the plan blindly (open loop), re-plans every 10 s from the measured
# state (closed loop) and compares both with the clairvoyant optimum of each run's true world.
# The 75 MB are 96 % of what the nominal channel can carry, so some worlds cannot carry them at all.
name: closed-loop-single-node
description: The paper's single node flown closed loop through 100 worlds that differ from its model
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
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
    initial_speed: 65 km/h                 # the default would be the midpoint, the same 65 km/h; written
                                           # out so that a sweep of speed.max does not move it
    data: 75 MB                            # the default path is symmetric about the AP: +-(T/2)*65 km/h
relaying: false
# The plan's energy on 400 intervals is 0.21 % above its grid limit (the free end speed:
# verification.grid_error_rel 2.1e-3), held to 0.5 % as in paper_single_node.yaml.
solver: {method: auto, intervals: 400, tolerance: 5e-3}
simulation:
  replan_every: 10 s              # the controller re-solves the rest of the mission this often
  runs: 100                       # Monte Carlo runs
  seed: 1
  truth:                          # how the real world differs from the planning model
    gain_error: {std: 2 dB}       # one offset per link and run, normal in dB
    path_loss_exponent_error: {std: 0.03}
    shadowing: {std: 4 dB, correlation_distance: 500 m}   # log-normal, correlated along each link's path
    speed_error: {std: 0.5 m/s, correlation_time: 30 s}   # flown speed minus commanded speed
  estimator: measured-gain        # the controller corrects its model by the gains it measured
  margin: 0.5                     # ... planning half a standard deviation of them below their mean
  measurement_noise: 1 dB         # each measured gain is off by this much (std), its own noise
