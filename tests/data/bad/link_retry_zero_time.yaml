# expect: 10: mission.params.link_retry_s: link_retry_s must be at least 0.1 s and link_wait_s not negat
# retries that would not advance the clock
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
mission:
  params: {link_retry_s: 1.0e-300}
