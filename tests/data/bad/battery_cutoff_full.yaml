# expect: 8: robots[0].battery: capacity_wh > 0, 0 <= cutoff_soc < 1, 0 < soc0 <= 1 required
# a battery cut off at full charge: validated, crashed in the run
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}, battery: {cutoff_soc: 1.0, reserve_soc: 1.0}}
