# SDR tests: one boat among three tags 25-60 m away on neighbouring channels, so one
# tuning of a reduced-rate SDR (100 kS/s) covers them all.
name: sdr-small
seed: 11
lake:
  outline: [[0, 0], [300, 0], [300, 200], [0, 200]]
tags:
  - {name: a, frequency_mhz: 48.500, position: [130, 110], depth_m: 0.5}
  - {name: b, frequency_mhz: 48.510, position: [160, 80], depth_m: 1.0}
  - {name: c, frequency_mhz: 48.530, position: [100, 140], depth_m: 0.8}
robots:
  - name: boat1
    start: {x_m: 100, y_m: 80, heading_deg: 0}
mission:
  controller: scripted
  duration_s: 600
  params:
    waypoints: [[110, 80]]
    return_home: false
