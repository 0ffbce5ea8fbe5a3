# expect: 5: tags[0].frequency_mhz: required field is missing
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - name: a
    position: [100, 100]
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
