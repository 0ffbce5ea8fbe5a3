# expect: 12: mission.params.detection_range_m: the coverage tour would need 4,999 lanes 20 m apart (lim
# coverage planning bounded: 100 km at 10 m range
lake:
  outline: [[0, 0], [100000, 0], [100000, 100000], [0, 100000]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  controller: executive
  params:
    detection_range_m: 10
