# Paper 6.3.1: 12 UAVs assemble an inverted V, then 4 are lost (here a fixed random draw: 3, 6, 8, 11)
# and the remaining 8 reform a line abreast (the paper's "column").
name: paper-6.3.1-dropout-reform-line-abreast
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
  - {command: assemble, point: [0, 2000], formation: {shape: inverted_v, spacing_m: 100, half_angle_deg: 45}}
  - {command: drop, aircraft: [3, 6, 8, 11], at_s: 200, formation: {shape: line_abreast, spacing_m: 100}}
