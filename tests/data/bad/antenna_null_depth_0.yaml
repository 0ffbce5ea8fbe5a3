# expect: 8: robots[0].antenna: front_back_db must be >= 0 and null_depth_db > 0
# from issue 21: validated, crashed in the run
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}, antenna: {null_depth_db: 0}}
