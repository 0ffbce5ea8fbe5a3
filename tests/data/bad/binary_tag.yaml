# expect: 9: description: tag !!binary is not allowed (plain YAML values only)
# only plain YAML values
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
description: !!binary aGVsbG8=
