# Two boats share a small lake (600 x 240 m, lanes 40 m apart): the three tags lie in boat1's
# strip, so boat2 is done with its own lanes first and takes some of boat1's over the
# zigbee link (tests/test_missions_fleet.py).
name: two-boats-small
seed: 3
lake:
  outline: [[0, 0], [600, 0], [600, 240], [0, 240]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [140, 100], depth_m: 4.5}
  - {name: b, frequency_mhz: 49.0, position: [470, 60], depth_m: 4.5}
  - {name: c, frequency_mhz: 49.5, position: [300, 20], depth_m: 4.5}
robots:
  - name: boat1
    start: {x_m: 20, y_m: 20, heading_deg: 0}
  - name: boat2
    start: {x_m: 580, y_m: 220, heading_deg: 180}
comms:
  base: [10, 10]
  links:
    - {a: boat1, b: boat2, kind: zigbee}
mission:
  controller: executive
  duration_s: 10800
  params:
    detection_range_m: 20
