# Two boats docked side by side (12 m apart) on the low-power link, sharing the small lake:
# boat1 (100 Wh) goes home at its reserve and releases its lanes while boat2, out of
# contact, waits on boat1's predicted route; boat2 docks next to boat1 later, hears the
# release there and leaves the dock for it (tests/test_missions_fleet.py).
name: two-boats-undock
seed: 3
lake:
  outline: [[0, 0], [600, 0], [600, 240], [0, 240]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [140, 100], depth_m: 4.5}
  - {name: b, frequency_mhz: 49.0, position: [470, 60], depth_m: 4.5}
  - {name: c, frequency_mhz: 49.5, position: [300, 20], depth_m: 4.5}
robots:
  - name: boat1
    start: {x_m: 572, y_m: 224, heading_deg: 180}
    battery: {capacity_wh: 100}
  - name: boat2
    start: {x_m: 580, y_m: 220, heading_deg: 180}
comms:
  base: [10, 10]
  links:
    - {a: boat1, b: boat2, kind: low_power}
mission:
  controller: executive
  duration_s: 10800
  params:
    detection_range_m: 20
