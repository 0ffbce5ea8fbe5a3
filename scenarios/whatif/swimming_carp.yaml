# What-if: a carp swims 500 m across the lake to an aggregation site and stops there; can a
# boat follow it with bearings, and is the fix at the site as good as beta-cautious's of a
# still tag?  The boat starts from where the carp was last known (a 30 m 1-sigma prior) and
# tracks it (twin.missions.tracking: a particle filter with the fish model's process noise),
# handing over to beta-cautious once the drift speed estimate stays under 0.03 m/s for 15 min.
#   twin run scenarios/whatif/swimming_carp.yaml
#   twin run scenarios/whatif/swimming_carp.yaml --set mission.params.mode=beta-cautious   # the baseline
#   python benchmarks/bench_tracking.py                                                  # both over seeds
name: swimming-carp
description: One boat follows a carp swimming to an aggregation site, then localizes it there.
seed: 17

lake:
  name: Long lake (idealized)
  origin: {lat_deg: 44.9931, lon_deg: -93.0577}   # for twin hil (GPS speaks lat/lon)
  season: summer
  outline:
    - [0, 0]
    - [900, 0]
    - [900, 500]
    - [0, 500]

tags:
  - name: carp1
    frequency_mhz: 48.600
    position: [150, 250]
    depth_m: 1.0
    motion:
      model: drift
      sites: [[650, 300]]
      cruise_mps: 0.12        # a carp's steady swim (~0.1-0.2 m/s)
      speed_sigma_mps: 0.03   # and its wander around it
      step_s: 60
      max_speed_mps: 0.3

robots:
  - name: boat1
    kind: boat
    start: {x_m: 100, y_m: 180, heading_deg: 0}
    battery: {capacity_wh: 500}
    servo: {step_deg: 30}     # quicker bearings for a moving tag: ~47 s instead of 90 s,
    receiver: {dwell_s: 3.0}  # about as accurate (README "Bearing time against accuracy")

comms:
  base: [60, 120]
  links:
    - {a: boat1, b: base, kind: wifi}

mission:
  controller: tracking
  duration_s: 14400
  precision_m: 5.0
  estimator: batch
  params:
    tag: carp1
    prior_xy_m: [165, 235]   # where it was last known
    prior_sigma_m: 30
    speed_sigma_mps: 0.03    # the fish model the tracker assumes (q of the walk) ...
    max_speed_mps: 0.3       # ... and its speed cap
