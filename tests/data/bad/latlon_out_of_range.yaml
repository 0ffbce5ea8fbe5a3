# expect: 7: tags[0].position_latlon: [1e+300, 5] is not a [lat, lon] in degrees
# lat/lon beyond the globe
lake:
  origin: {lat_deg: 45, lon_deg: -93}
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position_latlon: [1e300, 5]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
