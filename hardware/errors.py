"""Errors a hardware device call can end with (the SimPy event fails with one of these).

Controllers see them only through failed events; every one is a ``twin.devices.
DeviceError`` (re-exported here with ``DeviceTimeout``), so a controller that handles
``DeviceError`` handles a slow, dead or faulty device, real or simulated.
"""

from __future__ import annotations

from twin.devices import DeviceError, DeviceTimeout

__all__ = ["DeviceError", "DeviceTimeout", "LinkLost", "VehicleRefused", "ServoStall", "ReceiverSilent", "RigError"]


class LinkLost(DeviceError):
    """The device's link is down (no heartbeat, closed port)."""


class VehicleRefused(DeviceError):
    """The autopilot refused a command the mission cannot go on without (arming, GUIDED):
    the message carries its COMMAND_ACK result and the STATUSTEXT reasons it gave."""


class ServoStall(DeviceError):
    """The servo stopped short of its goal (overload, blocked antenna, torque off).

    ``angle_rad`` is where it stopped; ``detail`` what the servo reported. (All three are
    in ``args``: SimPy re-creates an exception from its args when it hands it on.)"""

    def __init__(self, message: str, angle_rad: float = float("nan"), detail: str = "") -> None:
        super().__init__(message, angle_rad, detail)
        self.message, self.angle_rad, self.detail = message, angle_rad, detail

    def __str__(self) -> str:
        return self.message


class ReceiverSilent(DeviceError):
    """The receiver's stream has gone quiet: no line (pulse or status) for too long."""


class RigError(ValueError):
    """A rig file that cannot be used: one line ``FILE:LINE: path: message``."""
