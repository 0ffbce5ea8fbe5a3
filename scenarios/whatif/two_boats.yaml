# What-if: with two boats instead of one, how many more carp are localized in a day, and how much sooner?
# Derived from scenarios/default.yaml (same lake, 15 carp, seed) by scenarios/whatif/derive.py; only this differs: a second boat, boat2, starting on the east shore with its own wifi link to the base and a zigbee link to boat1 (thesis ch 2: up to 1 km) over which the two share the work.
# Ask it with:
#   twin sweep scenarios/default.yaml scenarios/whatif/two_boats.yaml --runs 100 --out out/boats
name: phalen-two-boats
description: The default deployment with two boats, boat1 from the south-west and boat2 from the east shore.
seed: 20261213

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
  # the aggregation: five carp within ~30 m of each other
  - {name: carp01, frequency_mhz: 48.012, position: [905, 585], depth_m: 1.5}
  - {name: carp02, frequency_mhz: 48.153, position: [925, 600], depth_m: 1.2}
  - {name: carp03, frequency_mhz: 48.294, position: [895, 610], depth_m: 2.0}
  - {name: carp04, frequency_mhz: 48.435, position: [930, 575], depth_m: 1.0}
  - {name: carp05, frequency_mhz: 48.576, position: [912, 625], depth_m: 1.8}
  # lone fish around the lake
  - {name: carp06, frequency_mhz: 48.717, position: [200, 120], depth_m: 1.0}
  - {name: carp07, frequency_mhz: 48.858, position: [380, 650], depth_m: 1.5}
  - {name: carp08, frequency_mhz: 48.999, position: [1050, 250], depth_m: 0.8}
  - {name: carp09, frequency_mhz: 49.140, position: [700, 120], depth_m: 2.5}
  - {name: carp10, frequency_mhz: 49.281, position: [60, 420], depth_m: 1.2}
  - {name: carp11, frequency_mhz: 49.422, position: [560, 700], depth_m: 1.0}
  - {name: carp12, frequency_mhz: 49.563, position: [800, 420], depth_m: 3.0}
  - {name: carp13, frequency_mhz: 49.704, position: [330, 300], depth_m: 1.0,
     motion: {model: random_walk, speed_sigma_mps: 0.03}}
  - {name: carp14, frequency_mhz: 49.845, position: [1130, 480], depth_m: 1.5}
  - {name: carp15, frequency_mhz: 49.986, position: [650, 760], depth_m: 4.5}

robots:
  - name: boat1
    kind: boat
    start: {x_m: 40, y_m: 40, heading_deg: 30}
    speed_mps: 1.0
    battery: {capacity_wh: 500}
  - name: boat2
    kind: boat
    start: {x_m: 1150, y_m: 330, heading_deg: 180}
    speed_mps: 1.0
    battery: {capacity_wh: 500}

comms:
  base: [20, 10]
  links:
    - {a: boat1, b: base, kind: wifi}
    - {a: boat2, b: base, kind: wifi}
    - {a: boat1, b: boat2, kind: zigbee}

mission:
  # search the lake, initialize each detection by a Four-Path local search (thesis 8.2),
  # localize each tag with beta-cautious (Algorithm 5.1) to 5 m, and be home before the
  # battery reserve (robots[0].battery.reserve_soc) is spent: twin.missions.executive
  controller: executive
  duration_s: 21600
  precision_m: 5.0
  estimator: ekf
  params:
    detection_range_m: 100     # lanes 200 m apart (8.1: tags heard from 100-200 m)
    local_search: {strategy: four-path}
    localization: {beta: 0.1}
