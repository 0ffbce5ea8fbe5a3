# Hardware-in-the-loop GatherData (thesis 9.2): one small region, U* = 20 m^2 at sigma =
# 15 deg (R = 9.6 m), so one covering point and its three locations 12.1 m from it; two
# tags inside, heard from every location; the boat scans both and takes a bearing on each.
name: hil-gather
seed: 9
lake:
  origin: {lat_deg: 44.9931, lon_deg: -93.0577}
  outline: [[0, 0], [300, 0], [300, 200], [0, 200]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [148, 122], depth_m: 0.5}
  - {name: b, frequency_mhz: 48.7, position: [156, 114], depth_m: 1.0}
robots:
  - name: boat1
    start: {x_m: 120, y_m: 100, heading_deg: 0}
mission:
  controller: gather
  duration_s: 2400
  params:
    u_star_m2: 20
    sigma_deg: 15
    regions:
      - [[147, 113], [157, 113], [157, 123], [147, 123]]
    return_home: false
    scan_dwell_s: 6.0  # hear each tag for sure (~6 pulses): the HIL scans start a moment later than the sim's
