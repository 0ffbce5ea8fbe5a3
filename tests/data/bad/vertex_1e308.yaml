# expect: 4: lake.outline[1]: (1150, -1e+308) m is more than 1e+07 m from the origin
# from issue 21: GEOSException
lake:
  outline: [[0, 0], [1150, -1.0e+308], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
