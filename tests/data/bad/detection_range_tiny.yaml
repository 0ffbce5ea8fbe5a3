# expect: 12: mission.params.detection_range_m: the coverage tour would need 13,700 lanes 0.02 m apart (
# from issue 21: hung in coverage planning
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  controller: executive
  params:
    detection_range_m: 0.01
