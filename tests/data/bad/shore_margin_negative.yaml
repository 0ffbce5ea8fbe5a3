# expect: 12: mission.params.shore_margin_m: must be within [0, 1000] m
# from issue 21: never validated (Unreachable in the run)
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  controller: executive
  params:
    shore_margin_m: -1
