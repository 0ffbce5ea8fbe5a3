# expect: 4: lake.outline: no water is 3 m from the shore (the vehicles' clearance): the lake is too na
# a lake with no water 3 m from shore
lake:
  outline: [[0, 0], [1000, 0], [1000, 4], [0, 4]]
tags:
  - {frequency_mhz: 48.5, position: [500, 2]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 2}}
