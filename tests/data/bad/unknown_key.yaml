# expect: 5: lake.colour: unknown field
name: x
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
  colour: blue
tags: []
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
