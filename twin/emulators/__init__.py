"""Wire-level emulators: the simulated world served at the wire, for hardware-in-the-loop.

A MAVLink 2 vehicle on UDP loopback (``mavlink_vehicle``), a Dynamixel Protocol 2.0
servo on a pseudo-terminal (``dynamixel``), NMEA 0183 on a pseudo-terminal that a real
gpsd reads (``nmea``), and the receiver's per-pulse RSSI stream on UDP (``rssi``), all
driven by one ``EmuWorld`` (``world``) built from the twin's physics. ``hil`` starts them
for a scenario and runs the real drivers of ``hardware/`` against them. Everything binds
127.0.0.1.
"""
