# Paper 6.4.1 / Table 6: the 6.3.2 case with 6 UAVs, the comparison with classical consensus control.
name: paper-6.4.1-table6-six-uavs
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 6
  speed_mps: 30
  turn_radius_m: 300
  max_turn_deg: 90
  altitude_m: 300
  safe_distance_m: 50
  initial: {positions: [[0, 2000], [100, 1900], [100, 2100], [200, 1800], [200, 2200], [300, 1700]], heading_deg: 90}
network: {topology: random, loss: 0.0, delay_ms: 0, loss_by_round: [0.18, 0.09]}
timeline:
  - {command: switch, formation: {shape: v, spacing_m: 100, half_angle_deg: 45}}
