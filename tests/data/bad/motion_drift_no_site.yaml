# expect: 7: tags[0].motion.sites: drift needs at least one aggregation site [x_m, y_m]
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - frequency_mhz: 48.5
    position: [200, 150]
    motion: {model: drift}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
