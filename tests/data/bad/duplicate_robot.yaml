# expect: 7: robots[1].name: duplicate robot name 'boat1'
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags: []
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
  - name: boat1
    start: {x_m: 40, y_m: 20}
