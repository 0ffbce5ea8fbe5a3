# expect: 10: mission.params.laps: integer with 40 digits is too large (limit 9223372036854775807)
# from issue 21: OverflowError
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  params: {laps: 1000000000000000000000000000000000000000}
