"""Device interfaces a mission controller may use, and nothing else.

Each call that takes time returns a SimPy event; its value is the result. The same
controller code runs against the simulated devices of ``twin.sim`` (``simpy.Environment``)
and against the real ones of ``hardware/`` (``simpy.rt.RealtimeEnvironment``), so nothing
here knows a true position: only what a real robot can know.

Angles: radians, counter-clockwise from east. Positions: local ENU metres. A device call
that fails (dead, slow or faulty device) fails its event with a ``DeviceError``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import simpy


class DeviceError(RuntimeError):
    """A device did not do what was asked: the exception a failed device event carries.
    Subclasses take positional args only (SimPy re-raises as ``type(e)(*e.args)``)."""


class DeviceTimeout(DeviceError):
    """No answer from the device within the call's timeout."""


@dataclass(slots=True)
class Pose:
    """The robot's own estimate of where it is (GPS + compass/encoders), at ``t_s``. (A
    plain record, not frozen: a run asks for ~6,000, and a frozen init costs 4x as much.)"""

    x_m: float
    y_m: float
    heading_rad: float
    t_s: float
    fix: bool = True  # False while dead-reckoning through a GPS dropout


@dataclass(frozen=True)
class GotoResult:
    """How a ``Vehicle.goto`` ended: ``reached`` or why not (``reason``)."""

    reached: bool
    reason: str = ""  # "", "stopped", "battery empty", "outside geofence", "unreachable", "timeout", "link lost"
    distance_m: float = 0.0  # distance driven by this call


@dataclass(frozen=True, init=False)
class Pulse:
    """One received tag pulse: time of arrival and received signal strength. (Frozen; its
    ``__init__`` sets the fields in the instance's ``__dict__``, a third cheaper than the
    generated ``object.__setattr__`` per field: a run makes ~5,800 Pulses, ~4,500 Listenings.)"""

    t_s: float
    rssi_dbm: float

    def __init__(self, t_s: float, rssi_dbm: float) -> None:
        d = self.__dict__
        d["t_s"] = t_s
        d["rssi_dbm"] = rssi_dbm


@dataclass(frozen=True, init=False)
class Listening:
    """What a receiver heard while dwelling on one frequency. (Frozen; ``__init__`` as ``Pulse``'s.)"""

    frequency_mhz: float
    t_start_s: float
    dwell_s: float
    pulses: tuple[Pulse, ...]
    noise_floor_dbm: float

    def __init__(self, frequency_mhz: float, t_start_s: float, dwell_s: float, pulses: tuple[Pulse, ...],
                 noise_floor_dbm: float) -> None:
        d = self.__dict__
        d["frequency_mhz"] = frequency_mhz
        d["t_start_s"] = t_start_s
        d["dwell_s"] = dwell_s
        d["pulses"] = pulses
        d["noise_floor_dbm"] = noise_floor_dbm


@dataclass(frozen=True)
class GpsFix:
    x_m: float
    y_m: float
    t_s: float
    hdop: float = 1.0


@dataclass(frozen=True)
class BatteryState:
    soc: float  # state of charge, 0..1
    voltage_v: float
    power_w: float  # present draw
    energy_used_wh: float
    empty: bool = False


@dataclass(frozen=True)
class Message:
    src: str
    dst: str
    payload: Any
    t_sent_s: float
    t_received_s: float | None = None
    meta: dict = field(default_factory=dict)


@runtime_checkable
class Vehicle(Protocol):
    def goto(self, x_m: float, y_m: float) -> simpy.Event:
        """Drive to the point (routing around islands, inside the geofence). Value: GotoResult."""

    def stop(self) -> simpy.Event:
        """Stop and hold position. Value: None."""

    def pose(self) -> Pose:
        """The latest estimated pose (never the truth)."""


@runtime_checkable
class Servo(Protocol):
    min_angle_rad: float
    max_angle_rad: float

    def rotate_to(self, angle_rad: float) -> simpy.Event:
        """Turn the antenna to ``angle_rad`` relative to the robot's heading, within the
        rotation limits (cable wrap). Value: the angle reached (rad) once settled."""

    def angle(self) -> float:
        """Present antenna angle relative to the heading, rad."""


@runtime_checkable
class Receiver(Protocol):
    frequencies_mhz: tuple[float, ...]

    def listen(self, frequency_mhz: float, dwell_s: float) -> simpy.Event:
        """Tune to a frequency and collect pulses for ``dwell_s`` seconds. Value: Listening."""

    def scan(self, frequency_mhz: float, dwell_s: float) -> "DwellScan":
        """A sweep's listening on one frequency (a bearing: one dwell per servo step), whose
        pulses a receiver may compute together once the sweep is over (see ``DwellScan``).
        A receiver may also take ``expect(frequencies_mhz, dwell_s, repeat=False,
        servo_angles_rad=())``, a hint of the listens to come and of the servo angle of
        each pass (``drive_and_scan`` gives it; receivers without it are not asked): the
        simulated one computes the foreseen windows of a drive together."""


class DwellScan:
    """``Receiver.scan`` dwell by dwell, for receivers that hear as they go (hardware, HIL):
    ``listen()`` is ``receiver.listen(frequency_mhz, dwell_s)``, its value the Listening;
    nothing is left for ``results()``. A receiver that batches (the simulated one) returns
    an object with the same two methods whose ``listen()`` events take the same time but
    have the value None: their Listenings come, in order, from ``results()`` (call it
    once, after the last listen, also when a device error ended the sweep early)."""

    def __init__(self, receiver: "Receiver", frequency_mhz: float, dwell_s: float) -> None:
        self.receiver, self.frequency_mhz, self.dwell_s = receiver, float(frequency_mhz), float(dwell_s)

    def listen(self) -> simpy.Event:
        return self.receiver.listen(self.frequency_mhz, self.dwell_s)

    def results(self) -> list[Listening]:
        return []


@runtime_checkable
class Gps(Protocol):
    def fix(self) -> GpsFix | None:
        """The latest fix, or None during a dropout."""


@runtime_checkable
class Radio(Protocol):
    name: str

    def send(self, dst: str, payload: Any) -> simpy.Event:
        """Send a message. Value: True once handed to the link (delivery is not acknowledged)."""

    def receive(self) -> simpy.Event:
        """Next message addressed to this robot. Value: Message."""


@runtime_checkable
class Battery(Protocol):
    def state(self) -> BatteryState: ...


@dataclass
class Robot:
    """The devices of one robot, as a controller sees them."""

    name: str
    kind: str  # "boat" or "rover"
    vehicle: Vehicle
    servo: Servo
    receiver: Receiver
    gps: Gps
    radio: Radio
    battery: Battery
    home_xy_m: tuple[float, float] = (0.0, 0.0)
