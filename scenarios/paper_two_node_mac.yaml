# The paper's two-node multiple-access channel (Faqir, Kerrigan, Gunduz, CDC 2017, Section V-B).
# U1 and U2 fly parallel paths at 1000 m altitude, U1 over the access point (lateral 0 m) and
# U2 offset by 1000 m, both at a fixed 65 km/h, each with 25 MB. No relaying: both send to the
# AP on its band, a Gaussian MAC whose capacity region is the pentagon of the paper's Fig. 2.
# Paper: transmit energy 52.707 kJ (U1) and 26.77 kJ (U2), after 42 Ipopt iterations; the SIC
# priority rho(t) = 0 wherever both transmit: the disadvantaged U2 is decoded last.
name: paper-two-node-mac
description: Two UAVs at a fixed 65 km/h share the access point's band (paper, Section V-B)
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
