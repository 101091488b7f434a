# The fault campaign's drop-out scene: the switch, then aircraft 4 is lost and the five left form
# line abreast.
name: campaign-switch-drop
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 6
  initial: {positions: [[0, 2000], [100, 1900], [100, 2100], [200, 1800], [200, 2200], [300, 1700]], heading_deg: 90}
timeline:
  - {command: switch, formation: {shape: v, spacing_m: 100, half_angle_deg: 45}}
  - {command: drop, aircraft: [4], formation: {shape: line_abreast, spacing_m: 100}}
