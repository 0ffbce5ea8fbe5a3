# expect: 12: mission.params.shore_margin_m: no water is 13 m from the shore (the vehicles' 3 m clearanc
# from issue 21: Unreachable escaped the executive
lake:
  outline: [[0, 0], [1000, 0], [1000, 20], [0, 20]]
tags:
  - {frequency_mhz: 48.5, position: [500, 10]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 10}}
mission:
  controller: executive
  params:
    detection_range_m: 100
