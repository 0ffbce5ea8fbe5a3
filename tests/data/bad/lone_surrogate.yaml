# expect: 9: name: text contains a lone surrogate (U+D800)
# from issue 21: validates, then crashes printing it
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
name: "\ud800"
