# expect: 9: robots[0].speed_mps: must be a number
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags: []
robots:
  - name: boat1
    start: {x_m: 20, y_m: 20}
    kind: boat
    speed_mps: fast
