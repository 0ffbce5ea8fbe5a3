# expect: 11: comms.links[0]: need 0 <= base_loss < loss_at_half_range < loss_at_range <= 1 (wifi defaul
# from issue 21: validated, crashed in the run
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
comms:
  links:
    - {a: boat1, b: base, kind: wifi, loss_at_half_range: 0.3, loss_at_range: 0.2}
