# expect: 5: tags[0].position_latlon: lat/lon given but the lake has no origin
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position_latlon: [44.99, -93.05]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
