# expect: 12: mission.params.u_star_m2: about 
# U* = 0.5 m^2 over the whole lake: hundreds of thousands of measurement locations
lake:
  outline: [[0, 0], [4000, 0], [4000, 3000], [0, 3000]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  controller: gather
  params:
    u_star_m2: 0.5
    regions: [[[0, 0], [4000, 0], [4000, 3000], [0, 3000]]]
