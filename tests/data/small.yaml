# A small test lake: 400 x 300 m with a square island, two tags, one boat.
name: small
seed: 7
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
  islands:
    - [[180, 120], [220, 120], [220, 180], [180, 180]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [300, 150], depth_m: 0.5}
  - {name: b, frequency_mhz: 49.5, position: [100, 220], depth_m: 1.0}
robots:
  - name: boat1
    start: {x_m: 20, y_m: 20}
mission:
  controller: scripted
  duration_s: 7200
  params:
    waypoints: [[250, 90], [360, 110], [340, 230], [150, 270], [60, 160], [120, 140]]
