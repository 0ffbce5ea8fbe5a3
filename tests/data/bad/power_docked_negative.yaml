# expect: 10: robots[0].power.docked_w: must not be negative, not -5
# a robot that charges itself at the dock from nothing
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - name: boat1
    start: {x_m: 20, y_m: 20}
    power: {docked_w: -5}
