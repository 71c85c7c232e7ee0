# The paper's single-node case (Faqir, Kerrigan, Gunduz, CDC 2017, Section V-A).
# One UAV at 1000 m altitude flies a straight 21.67 km path over the access point in
# 20 minutes and must offload 75 MB. It may vary its speed between 30 and 100 km/h.
# Paper: total 309.50 kJ = 105.05 kJ transmit + 204.51 kJ propulsion, of which
# 48.01 kJ is the extra propulsion over flying the path at a constant 65 km/h.
name: paper-single-node
description: One UAV offloads 75 MB while free to vary its speed (paper, Section V-A)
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
# The paper's grid. With the end speed free the last interval is also v(T): the energy on 400
# intervals is 0.21 % above its limit (308.93 kJ; verification.grid_error_rel 2.1e-3), and 0.31 %
# at 78 MB: held to 0.5 %, as the paper's numbers are (solver.refine with 1e-3 ends on 3200).
solver: {method: auto, intervals: 400, tolerance: 5e-3}
