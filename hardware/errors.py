"""Errors a hardware device call can end with (the SimPy event fails with one of these).

Controllers see them only through failed events; every one is a ``DeviceError``, so a
controller that handles ``DeviceError`` handles a slow, dead or faulty device.
"""

from __future__ import annotations

try:  # the device interface may define the base class; fall back to our own
    from twin.devices import DeviceError as _Base  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - depends on twin.devices
    _Base = RuntimeError


class DeviceError(_Base):
    """A device did not do what was asked."""


class DeviceTimeout(DeviceError):
    """No answer from the device within the call's timeout (simulated/env seconds)."""


class LinkLost(DeviceError):
    """The device's link is down (no heartbeat, closed port)."""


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
