# The fault campaign's obstacle scene: the switch, then paper-6.2-scene1's crossing scaled to six
# aircraft 100 m apart (the area starts at x = 5000), reforming the V.
name: campaign-switch-avoid
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 6
  initial: {positions: [[0, 2000], [100, 1900], [100, 2100], [200, 1800], [200, 2200], [300, 1700]], heading_deg: 90}
timeline:
  - {command: switch, formation: {shape: v, spacing_m: 100, half_angle_deg: 45}}
  - command: avoid
    area: {center: [6500, 2000], length_m: 3000, width_m: 3000}
    obstacles:
      - {center: [5800, 2000], radius_m: 200}
      - {center: [6900, 2600], radius_m: 200}
      - {center: [7100, 1400], radius_m: 200}
    reform: {shape: v, spacing_m: 100, half_angle_deg: 45}
