# Paper 6.3.2: 12 UAVs flying an inverted V (reference at (0, 2000), heading east) switch to a V while
# 18 % of the links fail in the first communication event and 9 % in the second.
name: paper-6.3.2-link-loss-inverted-v-to-v
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 12
  speed_mps: 30
  turn_radius_m: 300
  max_turn_deg: 90
  altitude_m: 300
  safe_distance_m: 50
  initial: {positions: [[0, 2000], [100, 1900], [100, 2100], [200, 1800], [200, 2200], [300, 1700], [300, 2300], [400, 1600], [400, 2400], [500, 1500], [500, 2500], [600, 1400]], heading_deg: 90}
network: {topology: random, loss: 0.0, delay_ms: 0, loss_by_round: [0.18, 0.09]}
timeline:
  - {command: switch, formation: {shape: v, spacing_m: 100, half_angle_deg: 45}}
