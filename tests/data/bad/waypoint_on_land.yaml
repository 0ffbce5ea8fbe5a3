# expect: 11: mission.params.waypoints[1]: waypoint (900, 100) m is not on the water
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags: []
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  params:
    waypoints:
      - [100, 100]
      - [900, 100]
