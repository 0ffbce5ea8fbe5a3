# expect: 6: tags[0].position: tag at (200.0, 150.0) m is not in the lake's water
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
  islands: [[[180, 120], [220, 120], [220, 180], [180, 180]]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
