# What-if: four boats (two pairs, Theorem 6.1: sigma / sqrt(2)) instead of two on the Lake Staring trial of thesis 7.2.2.
# position is known only as a prior (30 m 1-sigma), talk over the low-power ad-hoc link
# (reliable to 10-20 m) and localize it with MULTI-STEP (Algorithm 7.1, twin.missions.multistep):
# each step one call of Algorithm 6.3, a bearing from each boat, a rendezvous to merge.
# The trials: two steps, about 1 km of combined travel, final errors 1.3-23.9 m.
#   twin run scenarios/whatif/lake_staring_multistep.yaml
name: lake-staring-multistep-four
description: Four boats, one tag, low-power links, MULTI-STEP (thesis 7.2.2, Theorem 6.1).
seed: 20120716

lake:
  name: Lake Staring (idealized)
  season: summer
  water_conductivity_us_cm: 350
  outline:
    - [0, 0]
    - [230, -20]
    - [460, 10]
    - [500, 200]
    - [470, 380]
    - [240, 420]
    - [30, 380]
    - [-20, 190]

tags:
  # on the docks near the south-east shore (Figure 7.2), shallow
  - {name: tag1, frequency_mhz: 48.500, position: [380, 60], depth_m: 0.75}

robots:
  - name: boat1
    kind: boat
    start: {x_m: 280, y_m: 160, heading_deg: 0}
  - name: boat2
    kind: boat
    start: {x_m: 284, y_m: 164, heading_deg: 0}
  - name: boat3
    kind: boat
    start: {x_m: 276, y_m: 164, heading_deg: 0}
  - name: boat4
    kind: boat
    start: {x_m: 280, y_m: 168, heading_deg: 0}

comms:
  base: [240, 380]
  links:
    - {a: boat1, b: boat2, kind: low_power}
    - {a: boat1, b: boat3, kind: low_power}
    - {a: boat1, b: boat4, kind: low_power}
    - {a: boat2, b: boat3, kind: low_power}
    - {a: boat2, b: boat4, kind: low_power}
    - {a: boat3, b: boat4, kind: low_power}
    - {a: boat1, b: base, kind: wifi}
    - {a: boat2, b: base, kind: wifi}
    - {a: boat3, b: base, kind: wifi}
    - {a: boat4, b: base, kind: wifi}

mission:
  controller: multistep
  duration_s: 7200
  precision_m: 5.0
  estimator: batch
  params:
    tag: tag1
    prior_xy_m: [360, 85]   # the prior of the initialization (thesis [6]): 30 m 1-sigma
    prior_sigma_m: 30
