# expect: 4: lake.season: must be one of 'summer', 'winter'
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
  season: spring
tags: []
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
