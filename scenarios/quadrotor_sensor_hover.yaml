# A quadrotor collects the data of two ground sensors and brings it to the access point.
# The rotary node Q (the reference aircraft of Zeng, Xu and Zhang, IEEE TWC 2019: rotor: {}) flies
# from above the AP over S1 and S2 and back, 6.1 km in 20 min: 5.1 m/s on average, below the 6.30 m/s
# where its power curve turns convex. So it time-shares hover and 6.30 m/s, and the optimum puts the
# hover where it pays: above each sensor while it collects, and near the AP while it forwards.
# One moving node among static ones is convex in its position domain (the rotor's power enters by
# its convex hull): certified global optimum.
name: quadrotor-sensor-hover
description: A quadrotor hovers over two ground sensors to collect their data and ferries it to the access point
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
access_points:
  - {id: AP, position: [0 m, 0 m, 0 m]}
nodes:
  - {id: S1, position: [1500 m, 0 m, 0 m], data: 30 MB, max_power: 0.1 W, buffer: 1 GB}
  - {id: S2, position: [3000 m, 500 m, 0 m], data: 30 MB, max_power: 0.1 W, buffer: 1 GB}
  - id: Q
    path: {waypoints: [[0 m, 0 m, 50 m], [1500 m, 0 m, 50 m], [3000 m, 500 m, 50 m], [0 m, 0 m, 50 m]]}
    speed: {min: 0 m/s, max: 30 m/s}
    initial_speed: 0 m/s
    rotor: {}
    data: 0 MB
    max_power: 10 W
    buffer: 1 GB
links: [[S1, Q], [S2, Q], [Q, AP]]
solver: {method: auto}
