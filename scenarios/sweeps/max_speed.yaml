# Energy against the maximum speed, for the paper's single node with 60 MB (30 km/h minimum).
# Faster far from the access point buys time to crawl past it. make sweep-speed
name: sweep-speed
description: The paper's single node, energy vs maximum speed
base: ../paper_single_node.yaml
set: {nodes.U1.initial_speed: 65 km/h}   # keep the path (and v(0)) of the paper as v_max moves
vary:
  nodes.U1.speed.max: {from: 70 km/h, to: 150 km/h, steps: 9}
  nodes.U1.data: [40 MB, 60 MB, 75 MB]
mode: grid
