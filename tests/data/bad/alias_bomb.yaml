# expect: 11: comms.links[5][2][5][6][6][0][2]: more than 250,000 values (an alias expanded too often?)
# from issue 21: 9 levels never return
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
comms:
  links:
  - &a0 [x, x, x, x, x, x, x, x, x]
  - &a1 [*a0,*a0,*a0,*a0,*a0,*a0,*a0,*a0,*a0]
  - &a2 [*a1,*a1,*a1,*a1,*a1,*a1,*a1,*a1,*a1]
  - &a3 [*a2,*a2,*a2,*a2,*a2,*a2,*a2,*a2,*a2]
  - &a4 [*a3,*a3,*a3,*a3,*a3,*a3,*a3,*a3,*a3]
  - &a5 [*a4,*a4,*a4,*a4,*a4,*a4,*a4,*a4,*a4]
  - &a6 [*a5,*a5,*a5,*a5,*a5,*a5,*a5,*a5,*a5]
  - &a7 [*a6,*a6,*a6,*a6,*a6,*a6,*a6,*a6,*a6]
  - &a8 [*a7,*a7,*a7,*a7,*a7,*a7,*a7,*a7,*a7]
  - &a9 [*a8,*a8,*a8,*a8,*a8,*a8,*a8,*a8,*a8]
