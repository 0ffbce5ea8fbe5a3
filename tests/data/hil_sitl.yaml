# HIL against ArduPilot SITL: one boat drives 10 m east and takes a bearing on one tag
# ~55 m away, twice at the same place (a fit may fail over the wire, about 1 sweep in 15),
# then the mission ends (HOLD, disarmed).
name: hil-sitl
seed: 5
lake:
  origin: {lat_deg: 44.9931, lon_deg: -93.0577}
  outline: [[0, 0], [300, 0], [300, 200], [0, 200]]
tags:
  - {name: a, frequency_mhz: 48.5, position: [150, 120], depth_m: 0.5}
robots:
  - name: boat1
    start: {x_m: 100, y_m: 80, heading_deg: 0}
mission:
  controller: scripted
  duration_s: 600
  params:
    waypoints: [[110, 80], [110, 80]]
    return_home: false
    scan_dwell_s: 6.0
