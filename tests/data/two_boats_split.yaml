# Two boats docked side by side at the west end of a long narrow lake (1200 x 80 m, two
# lanes 40 m apart, one each, driven away from home); boat1 is slow (0.35 m/s), so when
# boat2 is at the east end with its own lane done, boat1 is still far from the end of
# its lane and has no lane beyond it to grant: it splits the rest of it, and boat2
# searches the east piece, where tag a is (tests/test_missions_fleet.py).
name: two-boats-split
seed: 3
lake:
  outline: [[0, 0], [1200, 0], [1200, 80], [0, 80]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [1140, 4], depth_m: 4.5}
  - {name: b, frequency_mhz: 49.0, position: [300, 76], depth_m: 4.5}
robots:
  - name: boat1
    start: {x_m: 20, y_m: 36, heading_deg: 0}
    speed_mps: 0.35
  - name: boat2
    start: {x_m: 20, y_m: 44, heading_deg: 0}
comms:
  base: [10, 40]
  links:
    - {a: boat1, b: boat2, kind: zigbee}
mission:
  controller: executive
  duration_s: 14400
  params:
    detection_range_m: 20
    sweep: away-from-home
