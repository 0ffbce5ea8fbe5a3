# expect: 7: robots[0].start: robot starts at (-20.0, 20.0) m, outside the lake's water
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags: []
robots:
  - name: boat1
    start: {x_m: -20, y_m: 20}
