# fig:example_reachavoid: 4-DoF arm (100/140/180/80) reaches the ball and avoids the square, along a path of
# postures planned around the square before moving
presets: [stiff_ie]
steps: 400
body: {init_deg: [90.0, 0.0, 0.0, 0.0]}
planner: {enabled: true, pi: 4.0, speed: 0.4}
targets:
  - {name: ball, start: [280.0, 220.0], link: -1}
obstacles:
  - {name: square, start: [170.0, 260.0], radius: 35.0}
