# The separation contract in the climb-out: 12 aircraft launched from one catapult 6 s apart
# assemble an inverted V at (2000, 0), straight ahead, switch to line abreast, then cross an
# obstacle field in sub-formations and reform the line. aircraft.safe_distance_m 60 (horizontal),
# vertical_separation_m 30 (vertical): every airborne pair must keep one of the two.
name: safety-catapult-12-separation
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 12
  speed_mps: 30
  turn_radius_m: 300
  max_turn_deg: 90
  altitude_m: 300
  safe_distance_m: 60
  vertical_separation_m: 30
  launch: {point: [0, 0], interval_s: 6, heading_deg: 90}
network: {topology: full, loss: 0.0, delay_ms: 0}
timeline:
  - {command: assemble, point: [2000, 0], formation: {shape: inverted_v, spacing_m: 100, half_angle_deg: 45}}
  - {command: switch, formation: {shape: line_abreast, spacing_m: 100}}
  - command: avoid
    area: {center: [16000, 0], length_m: 8000, width_m: 6000}
    obstacles:
      - {center: [14000, 0], radius_m: 400}
      - {center: [16500, 1200], radius_m: 400}
      - {center: [16500, -1200], radius_m: 400}
      - {center: [18500, 0], radius_m: 300}
    reform: {shape: line_abreast, spacing_m: 100}
