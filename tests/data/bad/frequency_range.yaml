# expect: 5: tags[0].frequency_mhz: must be within 48-50 MHz
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 151.2, position: [100, 100]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
