# GatherData (thesis 9.2) over two regions, as in the windy-day trial at Lake Staring
# (thesis 9.4.2, Figure 9.10): sigma = pi/12 (15 deg) and U* = 20 m^2, so R = 9.6 m and a
# tag anywhere in a region is within 2R = 19.3 m of a covering point (Lemma 9.1: its
# uncertainty under 5.5 U* = 110 m^2). Four carp in the regions, one outside; an island
# between the regions the tour is routed around.
#   twin run scenarios/gather/two_regions.yaml --rerun gather.rrd
name: staring-two-regions
description: GatherData over two regions (U* 20 m^2, sigma 15 deg) on a small lake with an island; 4 carp inside, 1 outside.
seed: 20260916

lake:
  name: Lake Staring (idealized bay)
  origin: {lat_deg: 44.8339, lon_deg: -93.4547}
  season: summer
  outline:
    - [0, 0]
    - [260, -20]
    - [300, 120]
    - [240, 210]
    - [60, 200]
    - [-30, 100]
  islands:
    - [[120, 80], [160, 70], [170, 110], [130, 125]]

tags:
  - {name: carp01, frequency_mhz: 48.012, position: [62, 128], depth_m: 1.5}
  - {name: carp02, frequency_mhz: 48.153, position: [80, 140], depth_m: 1.2}
  - {name: carp03, frequency_mhz: 48.294, position: [215, 62], depth_m: 2.0}
  - {name: carp04, frequency_mhz: 48.435, position: [228, 48], depth_m: 1.0}
  - {name: carp05, frequency_mhz: 48.576, position: [150, 180], depth_m: 1.8}

robots:
  - name: boat1
    kind: boat
    start: {x_m: 20, y_m: 20, heading_deg: 30}
    speed_mps: 1.0
    battery: {capacity_wh: 500}

comms:
  base: [10, 10]
  links:
    - {a: boat1, b: base, kind: wifi}

mission:
  controller: gather
  duration_s: 43200
  precision_m: 10.0   # "localized" also needs the 1-sigma major axis under this
  estimator: batch
  params:
    u_star_m2: 20
    sigma_deg: 15
    regions:
      - [[50, 115], [90, 115], [90, 150], [50, 150]]
      - [[200, 35], [240, 35], [240, 75], [200, 75]]
