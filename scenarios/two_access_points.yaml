# One UAV on a diagonal track between two base stations.
# The base stations A and B stand 8.9 km apart; the UAV flies a 22.4 km diagonal over both, 1 km
# up, free to vary its speed between 30 and 100 km/h. Each base station has its own 100 kHz band:
# wherever both are in reach the node splits its power over the two bands by water-filling.
# One node: solved exactly (dual), certified global.
name: two-access-points
description: One UAV on a diagonal track between two base stations
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
access_points:
  - {id: A, position: [-4 km, -2 km, 0 m]}
  - {id: B, position: [4 km, 2 km, 0 m]}
nodes:
  - id: U1
    path: {from: [-10 km, -5 km, 1 km], to: [10 km, 5 km, 1 km]}
    speed: {min: 30 km/h, max: 100 km/h}
    initial_speed: 65 km/h
    data: 60 MB
    mass: 3 kg
    max_power: 100 W
    buffer: 1 GB
    drag: {parasitic: 9.26e-4, induced: 2250}
# On 400 intervals the energy is 0.16 % above its grid limit (the free end speed:
# verification.grid_error_rel 1.6e-3); solver.refine with the default 1e-3 ends on 1600.
solver: {method: auto, intervals: 400, tolerance: 3e-3}
