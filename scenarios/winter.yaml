# A winter deployment: a Husky-class rover on the ice of a ~1 km^2 Minnesota lake with an
# island (thesis ch 2, 5.6, 8.4). Under the ice carp gather in tight aggregations (8.2.2:
# 50-100 m apart in winter, whole populations in ~100 x 100 m): seven of the twelve tagged
# fish winter together off the deep basin east of the island (Definition 1), the rest are
# scattered. The rover drives at 1 m/s (thesis: 1 m/s typical, < 2 m/s); 0.4 m of ice
# and 0.1 m of snow cost the signal about 3 dB (twin.physics.propagation).
# The rover carries an 820 Wh pack, sized as the default boat's 500 Wh was: for about the
# thesis' 6 h (ch 2) of this mission, not of the gentler reference mission the kind's
# 480 Wh default is calibrated on (twin.physics.battery: 6 km in 6 h). The executive keeps
# the rover driving 70-75 % of the time (lanes 160 m apart, local searches, routes) at
# 159 W (120 W propulsion at 1 m/s, 39 W hotel), 131 W on average: 480 Wh would last
# 3.5 h (0.95 x 480 / 131), 820 Wh lasts 5.9 h. Measure it with
#   twin run scenarios/winter.yaml --summary s.json   (energy_wh / sim_time_s per robot)
name: gervais-winter
description: One rover on the ice, 12 tagged carp (an aggregation of 7), a lake of about 1 km^2 with an island.
seed: 20260117

lake:
  name: Lake Gervais (idealized)
  origin: {lat_deg: 45.0178, lon_deg: -93.0734}
  season: winter
  ice_thickness_m: 0.4
  snow_thickness_m: 0.1
  water_conductivity_us_cm: 400
  outline:
    - [0, 0]
    - [500, -40]
    - [950, 20]
    - [1220, 210]
    - [1200, 560]
    - [980, 800]
    - [560, 880]
    - [200, 800]
    - [-40, 560]
    - [-90, 240]
  islands:
    - [[380, 300], [520, 260], [600, 360], [520, 470], [390, 440]]

tags:
  # the winter aggregation: seven carp within ~40 m of each other in the deep basin
  - {name: carp01, frequency_mhz: 48.021, position: [860, 450], depth_m: 2.5}
  - {name: carp02, frequency_mhz: 48.162, position: [885, 470], depth_m: 2.0}
  - {name: carp03, frequency_mhz: 48.303, position: [845, 480], depth_m: 2.8}
  - {name: carp04, frequency_mhz: 48.444, position: [875, 430], depth_m: 2.2}
  - {name: carp05, frequency_mhz: 48.585, position: [900, 445], depth_m: 2.5}
  - {name: carp06, frequency_mhz: 48.726, position: [855, 420], depth_m: 3.0}
  - {name: carp07, frequency_mhz: 48.867, position: [880, 495], depth_m: 2.4}
  # scattered fish
  - {name: carp08, frequency_mhz: 49.008, position: [180, 150], depth_m: 1.5}
  - {name: carp09, frequency_mhz: 49.149, position: [300, 650], depth_m: 1.8}
  - {name: carp10, frequency_mhz: 49.290, position: [700, 720], depth_m: 2.0}
  - {name: carp11, frequency_mhz: 49.431, position: [1050, 250], depth_m: 1.2}
  - {name: carp12, frequency_mhz: 49.572, position: [650, 120], depth_m: 1.6}

robots:
  - name: rover1
    kind: rover
    start: {x_m: 60, y_m: 60, heading_deg: 20}
    speed_mps: 1.0
    battery: {capacity_wh: 820}

comms:
  base: [30, 30]
  links:
    - {a: rover1, b: base, kind: wifi}

mission:
  controller: executive
  duration_s: 21600
  precision_m: 5.0
  estimator: ekf
  params:
    detection_range_m: 80      # deep fish under ice: shorter range, lanes 160 m apart
    local_search: {strategy: four-path}
    localization: {beta: 0.1}
