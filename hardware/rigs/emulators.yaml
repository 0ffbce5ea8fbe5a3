# The twin's wire-level emulators (twin hil). "*" applies to every robot of the scenario;
# every "emulator" field is filled in at start-up with the emulator's real endpoint
# (UDP ports on 127.0.0.1, pseudo-terminal paths, the gpsd that twin hil starts).
name: emulators
description: MAVLink vehicle on UDP, Dynamixel on a pty, NMEA on a pty read by gpsd, RSSI on UDP
time_factor: 1.0
robots:
  - name: "*"
    vehicle:
      connection: emulator
      system_id: 1
      # MAVLink 2 signing on the emulated link (a test key; never reuse it on a boat)
      signing_key_hex: 7477696e2d68696c2d656d756c61746f722d7369676e696e672d6b65792d3031
      heartbeat_period_s: 1.0
      link_timeout_s: 5.0
      arrive_radius_m: 3.0
    servo:
      port: emulator
      baud: 1000000
      id: 1
      zero_ticks: 2048
      direction: 1
      min_deg: -180
      max_deg: 165
      tolerance_deg: 1.0
      settle_s: 0.5
      poll_s: 0.1
      packet_timeout_ms: 500   # the emulator shares a Python process (and its GIL) with the drivers: a busy machine stalls it for hundreds of ms
    receiver:
      transport: udp
      address: emulator
      silence_s: 5.0
    gps:
      source: gpsd
      gpsd: emulator
      device: emulator
    battery:
      source: vehicle
    radio:
      address: emulator
      peers: {base: emulator}
