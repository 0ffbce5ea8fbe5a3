# GatherData (thesis 9.2) over four regions of a lake, as in the simulated tour of
# Figure 9.2: the areas known to hold carp (a biologist's map of wintering sites, or an
# earlier search), measurement locations placed by PlaceSensors (Algorithm 9.1) so that
# any tag inside is localized under 5.5 U*, and one LKH tour through them from home,
# routed around the island. Six carp in the regions, one in open water.
#   twin run scenarios/gather/four_regions.yaml --rerun gather4.rrd
name: phalen-four-regions
description: GatherData over four regions of the default lake (U* 20 m^2, sigma 15 deg); 6 carp inside, 1 outside.
seed: 20261216

lake:
  name: Lake Phalen (idealized)
  origin: {lat_deg: 44.9931, lon_deg: -93.0577}
  season: summer
  water_conductivity_us_cm: 350
  outline:
    - [0, 0]
    - [420, -60]
    - [820, -30]
    - [1150, 80]
    - [1250, 330]
    - [1180, 620]
    - [900, 800]
    - [520, 860]
    - [180, 780]
    - [-60, 560]
    - [-120, 260]
  islands:
    - [[500, 330], [640, 290], [720, 400], [630, 490], [490, 450]]

tags:
  - {name: carp01, frequency_mhz: 48.012, position: [412, 392], depth_m: 1.5}
  - {name: carp02, frequency_mhz: 48.153, position: [428, 410], depth_m: 1.2}
  - {name: carp03, frequency_mhz: 48.294, position: [792, 392], depth_m: 2.0}
  - {name: carp04, frequency_mhz: 48.435, position: [612, 548], depth_m: 1.0}
  - {name: carp05, frequency_mhz: 48.576, position: [598, 232], depth_m: 1.8}
  - {name: carp06, frequency_mhz: 48.717, position: [620, 240], depth_m: 1.0}
  - {name: carp07, frequency_mhz: 48.858, position: [300, 600], depth_m: 1.5}

robots:
  - name: boat1
    kind: boat
    start: {x_m: 40, y_m: 40, heading_deg: 30}
    speed_mps: 1.0
    battery: {capacity_wh: 900}

comms:
  base: [20, 10]
  links:
    - {a: boat1, b: base, kind: wifi}

mission:
  controller: gather
  duration_s: 86400
  precision_m: 10.0   # "localized" also needs the 1-sigma major axis under this
  estimator: batch
  params:
    u_star_m2: 20
    sigma_deg: 15
    regions:   # west, east, north and south of the island
      - [[395, 375], [445, 375], [445, 425], [395, 425]]
      - [[770, 370], [815, 370], [815, 415], [770, 415]]
      - [[590, 525], [635, 525], [635, 570], [590, 570]]
      - [[580, 215], [640, 215], [640, 255], [580, 255]]
