"""The paper's published values (Faqir, Kerrigan, Gündüz, CDC 2017, Section V) and tolerances."""

KJ = 1e3
MB = 8e6

# Single node, 75 MB, 30..100 km/h.
PAPER_TOTAL_J = 309.50 * KJ
PAPER_TRANSMIT_J = 105.05 * KJ
PAPER_PROPULSION_J = 204.51 * KJ
PAPER_EXTRA_PROPULSION_J = 48.01 * KJ
TOTAL_RTOL = 0.005
PARTS_RTOL = 0.01
EXTRA_RTOL = 0.03

# Fixed 65 km/h: the most data, and the transmit energy that limit uses.
FIXED_SPEED_CAPACITY_BITS = 55.97 * MB
FIXED_SPEED_CAPACITY_TRANSMIT_J = 120.00 * KJ

# Most data that can be offloaded in 20 min (paper: "up to 78 MB"; "approximately 56 MB").
VARIABLE_SPEED_CAPACITY_BITS = 78.1 * MB

# Two nodes at a fixed 65 km/h, lateral 0 and 1000 m, 25 MB each, no relaying: transmit energy.
PAPER_MAC_U1_TRANSMIT_J = 52.707 * KJ
PAPER_MAC_U2_TRANSMIT_J = 26.77 * KJ
MAC_RTOL = 0.005
PAPER_MAC_IPOPT_ITERATIONS = 42
