"""twin: a discrete-event field-trial simulator and digital twin for robots that
localize radio-tagged fish with a rotating directional antenna.

Conventions everywhere: local ENU metres (x east, y north), angles in radians counter-
clockwise from +x (the thesis' convention, Eq 3.2), time in seconds.
"""

__version__ = "0.1.0"
