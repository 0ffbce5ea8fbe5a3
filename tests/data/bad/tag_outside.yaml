# expect: 5: tags[0].position: tag at (500.0, 100.0) m is not in the lake's water
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [500, 100]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
