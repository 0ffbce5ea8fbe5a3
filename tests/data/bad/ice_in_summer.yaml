# expect: 4: lake.ice_thickness_m: ice or snow on a summer lake
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
  ice_thickness_m: 0.3
tags: []
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
