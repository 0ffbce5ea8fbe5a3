# expect: 7: tags[0].motion.sites[1]: site (450.0, 100.0) m is not in the lake's water
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - frequency_mhz: 48.5
    position: [200, 150]
    motion: {model: diurnal, sites: [[100, 100], [450, 100]]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
