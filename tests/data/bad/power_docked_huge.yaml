# expect: 10: robots[0].power.docked_w: must be at most 1000 W
# a docked robot drawing more than any robot's whole hotel load (kW typed for W)
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - name: boat1
    start: {x_m: 20, y_m: 20}
    power: {docked_w: 2500}
