# expect: 9: not UTF-8 text (byte 0xe4)
# from issue 21: UnicodeDecodeError
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
name: smäll
