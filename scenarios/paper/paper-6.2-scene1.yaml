# Paper 6.2 scene 1: 8 UAVs in line abreast (Table 4, flying east) cross the 10 km x 10 km area
# centred at (7000, 5000) with the Table 3 obstacles in sub-formations, then reform a V.
name: paper-6.2-scene1-obstacle-avoidance
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 8
  speed_mps: 30
  turn_radius_m: 300
  max_turn_deg: 90
  altitude_m: 300
  safe_distance_m: 50
  initial: {positions: [[1000, 3000], [1000, 6500], [1000, 3500], [1000, 6000], [1000, 4000], [1000, 5500], [1000, 4500], [1000, 5000]], heading_deg: 90}
network: {topology: full, loss: 0.0, delay_ms: 0}
timeline:
  - command: avoid
    area: {center: [7000, 5000], length_m: 10000, width_m: 10000}
    obstacles:
      - {center: [3000, 7000], radius_m: 500}
      - {center: [4000, 3000], radius_m: 500}
      - {center: [6500, 5000], radius_m: 500}
      - {center: [11000, 3000], radius_m: 900}
      - {center: [11000, 6000], radius_m: 600}
    reform: {shape: v, spacing_m: 100, half_angle_deg: 45}
