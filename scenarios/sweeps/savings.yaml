# What the optimum saves against today's policies, against the data load: the paper's single node
# (free speed, 30..100 km/h) against cruising at 65 km/h with full power, constant power or
# water-filling (aerocomm compare at every point). Above 55.97 MB no cruise policy delivers.
# make sweep-savings
name: sweep-savings
description: The paper's single node, the optimum's savings against today's policies vs data load
base: ../paper_single_node.yaml
vary:
  nodes.U1.data: {from: 5 MB, to: 75 MB, steps: 15}
outputs: {compare: true}
