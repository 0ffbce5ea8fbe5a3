# expect: 11: mission.params.regions: GatherData needs at least one region
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  controller: gather
  params:
    u_star_m2: 20
