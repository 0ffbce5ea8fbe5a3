# Two boats docked side by side at the west end of a long lake (1200 x 160 m, two lanes
# 80 m apart, one each, driven away from home). boat1 meets an aggregation of four tags
# near the east end of its lane (too little of the lane is left there to split); its local
# search initializes all four and it localizes them one after the other, while boat2
# (0.8 m/s, 100 m from the tags on its lane) is done at the east end with no lane left to
# get. Before, boat2 stood by there until boat1 was done; now it asks, and boat1 hands it
# the queued tags it would reach last, with their priors (tests/test_missions_fleet.py).
name: two-boats-queue
seed: 3
lake:
  outline: [[0, 0], [1200, 0], [1200, 160], [0, 160]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [1104, 10], depth_m: 3.0}
  - {name: b, frequency_mhz: 49.0, position: [1110, 13], depth_m: 3.0}
  - {name: c, frequency_mhz: 49.5, position: [1113, 7], depth_m: 3.0}
  - {name: d, frequency_mhz: 50.0, position: [1106, 5], depth_m: 3.0}
robots:
  - name: boat1
    start: {x_m: 20, y_m: 76, heading_deg: 0}
  - name: boat2
    start: {x_m: 20, y_m: 84, heading_deg: 0}
    speed_mps: 0.8
comms:
  base: [10, 80]
  links:
    - {a: boat1, b: boat2, kind: zigbee}
mission:
  controller: executive
  duration_s: 14400
  params:
    detection_range_m: 40
    sweep: away-from-home
