# expect: 9: robots[0].battery.capacity_wh: must be positive
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags: []
robots:
  - name: boat1
    start: {x_m: 20, y_m: 20}
    battery:
      capacity_wh: 0
