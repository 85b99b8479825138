# fig:example_octopus: 28-DoF tree (trunk, two branches, four tips; models/kinematic_tree.py), four tips to
# four targets
presets: [stiff_ie]
steps: 600
body: {length_unit: 80.0}
reach_tolerance: 15.0
targets:
  - {name: target_la, start: [-250.0, 300.0], link: la4}
  - {name: target_lb, start: [-100.0, 430.0], link: lb4}
  - {name: target_ra, start: [120.0, 420.0], link: ra4}
  - {name: target_rb, start: [260.0, 280.0], link: rb4}
