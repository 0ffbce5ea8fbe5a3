# expect: 9: description[0]: an alias inside its own anchor (a recursive value)
# from issue 21: RecursionError
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
description: &L [*L]
