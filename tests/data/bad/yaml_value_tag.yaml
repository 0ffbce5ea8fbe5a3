# expect: 10: comms: YAML merge keys are not supported
# a merge key
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
comms:
  <<: {report_period_s: 5}
