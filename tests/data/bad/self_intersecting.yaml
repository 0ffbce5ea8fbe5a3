# expect: 3: lake.outline: outline is not a simple polygon
lake:
  outline: [[0, 0], [400, 300], [400, 0], [0, 300]]
tags: []
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
