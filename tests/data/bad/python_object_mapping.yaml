# expect: 9: comms: tag !!python/object/apply:os.system is not allowed (plain YAML values only)
# from issue 21
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
tags:
  - {frequency_mhz: 48.5, position: [200, 150]}
robots:
  - {name: boat1, start: {x_m: 20, y_m: 20}}
comms: !!python/object/apply:os.system {args: [echo]}
