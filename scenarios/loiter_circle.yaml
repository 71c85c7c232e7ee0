# One UAV free to vary its speed on a loiter circle off the access point.
# The circle (radius 2 km, 1 km up) is centred 3 km from the AP, so the node passes 1 km from
# it and 5 km away each turn; 1.5 turns (18.85 km) in 20 minutes at 30..100 km/h. The node
# slows down where the channel is good and hurries through the far side. Certified global (dual).
name: loiter-circle
description: One UAV on a loiter circle off the access point, free to vary its speed
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
access_point: {position: [0 m, 0 m, 0 m]}
nodes:
  - id: U1
    path: {circle: {center: [3 km, 0 m], radius: 2 km, altitude: 1 km, start_angle: 0 deg, turns: 1.5,
                    direction: ccw}}
    speed: {min: 30 km/h, max: 100 km/h}
    initial_speed: 56.55 km/h
    data: 50 MB
    mass: 3 kg
    max_power: 100 W
    buffer: 1 GB
    drag: {parasitic: 9.26e-4, induced: 2250}
solver: {method: auto, intervals: 400}
