# Hardware-in-the-loop MULTI-STEP (tests/test_hil_multistep.py): two boats 50 m from a tag
# on the low-power link (lossy beyond 10 m, nothing past 20 m), two steps of Algorithm 7.1.
name: hil-multistep
seed: 11
lake:
  origin: {lat_deg: 44.9931, lon_deg: -93.0577}
  outline: [[0, 0], [300, 0], [300, 200], [0, 200]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [150, 120], depth_m: 0.5}
robots:
  - name: boat1
    start: {x_m: 110, y_m: 90, heading_deg: 0}
  - name: boat2
    start: {x_m: 114, y_m: 94, heading_deg: 0}
comms:
  links:
    - {a: boat1, b: boat2, kind: low_power}
mission:
  controller: multistep
  duration_s: 2400
  precision_m: 5.0
  params:
    tag: a
    prior_xy_m: [140, 112]
    prior_sigma_m: 15
    max_steps: 2
    max_count: 1
    return_home: false
