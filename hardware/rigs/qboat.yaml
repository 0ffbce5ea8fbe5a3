# An OceanScience QBoat-class survey boat running ArduPilot Rover (boat frame), with the
# loop antenna on a Dynamixel XM430-W350 behind a U2D2, the analyser laptop exporting
# per-pulse RSSI on UDP, a USB GPS read by gpsd, and wifi to the base. Adjust ports,
# addresses and the servo calibration to the boat at hand; `twin validate` style errors
# (FILE:LINE: field: message) point at anything wrong.
name: qboat
description: QBoat + ArduPilot Rover (MAVLink 2 over a SiK radio), XM430 antenna servo, gpsd, wifi
time_factor: 1.0
robots:
  - name: boat1
    vehicle:
      connection: /dev/serial/by-id/usb-3D_Robotics_SiK_radio-if00-port0   # or udpout:192.168.2.2:14550
      baud: 57600
      system_id: 1
      component_id: 1
      gcs_system_id: 255           # ArduPilot's GCS failsafe counts only heartbeats from MAV_GCS_SYSID (255)
      signing_key_file: mavlink-signing.key   # 64 hex digits; put it on the autopilot: twin rig provision-signing
      heartbeat_period_s: 1.0
      link_timeout_s: 5.0          # no vehicle HEARTBEAT this long: link lost, HOLD
      arrive_radius_m: 3.0         # like WP_RADIUS
      goto_resend_s: 2.0
      hold_mode: HOLD
      ready_timeout_s: 120         # bring-up: GPS 3D fix, EKF position, home (a cold GPS takes a while)
      autopilot_params:            # read at bring-up, set if different (apply_params: false only warns)
        FS_GCS_ENABLE: 1           # GCS failsafe on (ArduPilot's default is off)
        FS_GCS_TIMEOUT: 5          # s without our heartbeat
        FS_ACTION: 2               # Hold
      apply_params: true
    servo:
      port: /dev/serial/by-id/usb-FTDI_USB__-__Serial_Converter-if00-port0   # U2D2
      baud: 57600
      id: 1
      zero_ticks: 2048             # Present Position with the loop plane along the bow: calibrate
      direction: 1                 # +1 if increasing ticks turn the antenna counter-clockwise from above
      min_deg: -180                # cable wrap
      max_deg: 165
      profile_velocity: 44         # 0.229 rpm units: ~60 deg/s
      tolerance_deg: 1.5
      settle_s: 0.5
      stall_current_ma: 900
      stall_s: 1.0
    receiver:
      transport: udp
      address: 127.0.0.1:5600      # the analyser script sends P/N lines here (hardware/rssi_receiver.py)
      tune: true
      frequency_tolerance_khz: 2.5
      rssi_offset_db: 0.0          # calibrate against a reference tag
      silence_s: 5.0
    gps:
      source: gpsd
      gpsd: 127.0.0.1:2947
      stale_s: 3.0
    battery:
      source: vehicle
      capacity_wh: 500
      cells_series: 4
    radio:
      transport: udp
      address: 0.0.0.0:5700        # the boat's wifi interface: told otherwise on purpose
      peers: {base: 192.168.2.10:5700}
