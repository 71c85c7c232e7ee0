# Energy against the data load, free speed (30..100 km/h) against a fixed 65 km/h, up to the
# variable-speed capacity (78.14 MB). Above 55.97 MB the fixed speed is infeasible.
# make sweep-data
name: sweep-data
description: The paper's single node, energy vs data load, variable vs fixed speed
base: ../paper_single_node.yaml
vary:
  nodes.U1.data: {from: 10 MB, to: 78 MB, steps: 18}
  nodes.U1.speed: [{min: 30 km/h, max: 100 km/h}, 65 km/h]
mode: grid
outputs: {solutions: false}
