# expect: 9: comms.links[0].b: no robot named 'boat9'
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags: []
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
comms:
  links:
    - {a: boat1, b: boat9}
