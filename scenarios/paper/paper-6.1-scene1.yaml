# Paper 6.1 scene 1 (Table 1): 12 UAVs launched 5 s apart assemble an inverted V at A = (0, 2000),
# then switch to V. Full connectivity; x interval 100 m; V half angle 45 deg; D adaptive.
name: paper-6.1-scene1-assemble-inverted-v-switch-v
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
  - {command: switch, formation: {shape: v, spacing_m: 100, half_angle_deg: 45}}
