# expect: 6: tags[1].frequency_mhz: duplicate frequency 48.5
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [100, 100]}
  - {frequency_mhz: 48.5, position: [200, 100]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
