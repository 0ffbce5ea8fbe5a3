# expect: 4: lake.outline[1]: (4e+08, 0) m is more than 1e+07 m from the origin
# from issue 21: hung in coverage planning
lake:
  outline: [[0, 0], [400000000, 0], [400000000, 300000000], [0, 300000000]]
tags:
  - {frequency_mhz: 48.5, position: [200000000, 150000000]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  controller: executive
  params:
    sweep: toward-home
