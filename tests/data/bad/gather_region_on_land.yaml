# expect: 13: mission.params.regions[1]: region does not overlap the lake
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  controller: gather
  params:
    regions:
      - [[100, 100], [150, 100], [150, 150]]
      - [[500, 100], [550, 100], [550, 150]]
