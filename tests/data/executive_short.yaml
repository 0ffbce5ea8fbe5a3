# Executive resume test mission: one boat, a small lake, two tags 50 m apart (one local search initializes both), an hour.
name: executive-short
seed: 7
lake:
  origin: {lat_deg: 44.9931, lon_deg: -93.0577}
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [120, 200], depth_m: 0.5}
  - {name: b, frequency_mhz: 49.1, position: [160, 230], depth_m: 0.5}
robots:
  - name: boat1
    start: {x_m: 30, y_m: 30, heading_deg: 0}
mission:
  controller: executive
  duration_s: 3600
