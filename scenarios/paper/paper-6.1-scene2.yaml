# Paper 6.1 scene 2: as scene 1, but assemble a V and switch to the paper's "column", which is a
# line abreast (perpendicular to the direction of flight), y interval 100 m.
name: paper-6.1-scene2-assemble-v-switch-line-abreast
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 12
  speed_mps: 30
  turn_radius_m: 300
  max_turn_deg: 90
  altitude_m: 300
  safe_distance_m: 50
  launch: {point: [0, 0], interval_s: 5, heading_deg: 90}
network: {topology: full, loss: 0.0, delay_ms: 0}
timeline:
  - {command: assemble, point: [0, 2000], formation: {shape: v, spacing_m: 100, half_angle_deg: 45}}
  - {command: switch, formation: {shape: line_abreast, spacing_m: 100}}
