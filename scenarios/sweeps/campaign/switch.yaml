# The fault campaign's first scene (benchmarks/campaign_scenes.py): the six aircraft of
# paper-6.4.1-table6 flying east in an inverted V switch to a V. The sweep SPEC sets the network.
name: campaign-switch
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft:
  count: 6
  initial: {positions: [[0, 2000], [100, 1900], [100, 2100], [200, 1800], [200, 2200], [300, 1700]], heading_deg: 90}
timeline:
  - {command: switch, formation: {shape: v, spacing_m: 100, half_angle_deg: 45}}
