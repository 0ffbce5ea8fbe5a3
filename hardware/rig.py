"""Rig files: which real device each robot of a scenario uses, and how it is wired.

A rig is YAML, checked field by field like a scenario (``twin.scenario.build``): every
problem is one line ``FILE:LINE: path.to.field: what is wrong`` (``RigError``, the
scenario loader's ``ScenarioError``). The value ``emulator`` in a connection field means
"the endpoint of the twin's wire-level emulator", filled in by ``twin hil`` at start-up
(``with_endpoints``); a plain ``twin run --hardware`` refuses it.

Addresses are ``HOST:PORT``; everything the twin itself binds is 127.0.0.1 unless a rig
says otherwise.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from twin.scenario.build import Builder
from twin.scenario.errors import FieldError, ScenarioError
from twin.scenario.yamltree import load_located, read_yaml_file

RigError = ScenarioError
EMULATOR = "emulator"
RIGS_DIR = Path(__file__).resolve().parent / "rigs"


def _address(value: str, name: str) -> None:
    if value == EMULATOR:
        return
    host, sep, port = value.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise FieldError(name, f"must be HOST:PORT or 'emulator', not {value!r}")


def _loopback(address: str) -> bool:
    host = address.rpartition(":")[0]
    return host in ("localhost", "::1") or host.startswith("127.")


def split_address(value: str) -> tuple[str, int]:
    host, _, port = value.rpartition(":")
    return host, int(port)


@dataclass
class VehicleRig:
    """A MAVLink vehicle (ArduPilot Rover, boat frame or any rover)."""

    connection: str  # pymavlink connection string: udpout:HOST:PORT, udpin:..., tcp:..., /dev/ttyUSB0
    baud: int = 57600  # serial telemetry radios only
    system_id: int = 1  # the vehicle's MAVLink system id
    component_id: int = 1
    gcs_system_id: int = 255  # ours: ArduPilot's GCS failsafe counts only MAV_GCS_SYSID's heartbeats (default 255)
    gcs_component_id: int = 190  # MAV_COMP_ID_MISSIONPLANNER
    bind_address: str | None = None  # local HOST:PORT of a udpout: link (default 127.0.0.1, any port)
    signing_key_hex: str | None = None  # 64 hex digits (32-byte MAVLink 2 signing key)
    signing_key_file: str | None = None  # file holding the key as hex (keeps it out of the rig)
    heartbeat_period_s: float = 1.0  # our GCS heartbeat
    link_timeout_s: float = 5.0  # no vehicle HEARTBEAT this long: link lost -> HOLD
    arrive_radius_m: float = 3.0  # arrived when GLOBAL_POSITION_INT is this close to the target
    goto_resend_s: float = 2.0  # resend SET_POSITION_TARGET_GLOBAL_INT this often while driving
    goto_timeout_factor: float = 3.0  # give up after factor * distance / speed + 60 s
    command_timeout_s: float = 3.0  # COMMAND_ACK / mode change wait
    hold_mode: str = "HOLD"  # ArduPilot Rover mode on stop and link loss
    geofence_margin_m: float = 2.0  # refuse targets closer than this to the shore
    ready_timeout_s: float = 120.0  # bring-up: heartbeat, GPS fix, EKF position and home within this
    # the autopilot's safety parameters, read at bring-up (ArduPilot Rover: GCS failsafe on,
    # after FS_GCS_TIMEOUT s without our heartbeat, action Hold)
    autopilot_params: dict[str, float] = field(default_factory=lambda: {
        "FS_GCS_ENABLE": 1.0, "FS_GCS_TIMEOUT": 5.0, "FS_ACTION": 2.0})
    apply_params: bool = True  # set differing autopilot_params (PARAM_SET); false: only warn

    def validate(self) -> None:
        if self.signing_key_hex is not None:
            try:
                key = bytes.fromhex(self.signing_key_hex)
            except ValueError:
                raise FieldError("signing_key_hex", "must be hex digits") from None
            if len(key) != 32:
                raise FieldError("signing_key_hex", f"must be 32 bytes (64 hex digits), not {len(key)}")
        if self.signing_key_hex and self.signing_key_file:
            raise FieldError("signing_key_file", "give signing_key_hex or signing_key_file, not both")
        if self.bind_address is not None:
            _address(self.bind_address, "bind_address")
        elif self.connection.startswith("udpout:") and not _loopback(self.connection[len("udpout:"):]):
            raise FieldError("bind_address", f"{self.connection} is not on this machine: name the local "
                                             f"address to send from (bind_address: HOST:PORT, PORT 0: any)")
        for pname, value in self.autopilot_params.items():
            if not pname or len(pname) > 16 or not pname.replace("_", "").isalnum() or not math.isfinite(value):
                raise FieldError(f"autopilot_params.{pname}", "must be an autopilot parameter name "
                                                              "(at most 16 characters) and a finite number")
        for name in ("heartbeat_period_s", "link_timeout_s", "arrive_radius_m", "goto_resend_s",
                     "goto_timeout_factor", "command_timeout_s", "ready_timeout_s"):
            if getattr(self, name) <= 0:
                raise FieldError(name, "must be positive")

    def signing_key(self, base: Path) -> bytes | None:
        """The 32-byte key, or None (unsigned); a key file that cannot be read or does not
        hold exactly 64 hex digits is a ``ValueError`` naming the file."""
        if self.signing_key_hex:
            return bytes.fromhex(self.signing_key_hex)
        if self.signing_key_file:
            p = self.signing_key_path(base)
            try:
                text = p.read_text(encoding="ascii").strip()
                key = bytes.fromhex(text)
            except OSError as exc:
                raise ValueError(f"signing_key_file {p}: cannot read: {exc.strerror or exc}") from None
            except ValueError:
                raise ValueError(f"signing_key_file {p}: must hold 64 hex digits") from None
            if len(key) != 32:
                raise ValueError(f"signing_key_file {p}: must hold a 32-byte key (64 hex digits), "
                                 f"not {len(key)} bytes")
            return key
        return None

    def signing_key_path(self, base: Path) -> Path:
        p = Path(self.signing_key_file)
        return p if p.is_absolute() else base / p


@dataclass
class ServoRig:
    """A Dynamixel X-series servo over Protocol 2.0 (XM430 control table)."""

    port: str  # serial device (U2D2: /dev/ttyUSB0) or 'emulator'
    baud: int = 57600
    id: int = 1
    zero_ticks: int = 2048  # Present Position with the loop plane along the bow
    direction: Literal[1, -1] = 1  # +1: increasing ticks turn the antenna counter-clockwise seen from above
    ticks_per_rev: int = 4096
    min_deg: float = -180.0  # cable-wrap limits, relative to the heading
    max_deg: float = 165.0
    profile_velocity: int = 0  # register 112, units 0.229 rpm; 0 = as fast as it goes
    tolerance_deg: float = 1.5  # settled when within this of the goal and not Moving
    settle_s: float = 0.5  # let the antenna stop swinging
    stall_current_ma: float = 900.0  # Present Current above this while not moving: stalled
    stall_s: float = 1.0  # ...for this long
    move_timeout_s: float = 20.0  # a move not finished by then is a stall
    poll_s: float = 0.1  # feedback polling period while moving
    io_timeout_s: float = 1.0  # one register transaction (env s; at least CALL_WALL_S of wall time)
    packet_timeout_ms: float = 0.0  # floor on the SDK's status-packet wait (0: the SDK's ~34 ms)

    def validate(self) -> None:
        if not 0 <= self.id <= 252:
            raise FieldError("id", f"must be 0..252, not {self.id}")
        if self.min_deg >= self.max_deg:
            raise FieldError("max_deg", "must be greater than min_deg")
        for name in ("tolerance_deg", "stall_current_ma", "stall_s", "move_timeout_s", "poll_s", "io_timeout_s"):
            if getattr(self, name) <= 0:
                raise FieldError(name, "must be positive")


@dataclass
class ReceiverRig:
    """Per-pulse RSSI lines from a receiver's host software (``hardware.rssi_receiver``),
    or ``transport: sdr``: IQ samples through the twin's pulse detector (``twin.sdr``)
    from an RTL-SDR dongle (``sdr_source: rtlsdr``) or a SigMF recording replayed on the
    mission clock (``sdr_source: sigmf``, ``recording``)."""

    transport: Literal["udp", "serial", "sdr"] = "udp"
    address: str | None = None  # udp: HOST:PORT we bind (default 127.0.0.1:5600) or 'emulator'
    port: str | None = None  # serial device
    baud: int = 115200
    tune: bool = True  # send "F,<MHz>" lines back so a tunable receiver follows the dwell
    frequency_tolerance_khz: float = 2.5  # a pulse line counts for the tuned frequency within this
    rssi_offset_db: float = 0.0  # calibration added to every reported RSSI
    noise_floor_dbm: float = -125.0  # used until the receiver reports one
    silence_s: float = 5.0  # no line at all this long: the receiver is silent
    # transport: sdr
    sdr_source: Literal["rtlsdr", "sigmf", "emulator"] = "rtlsdr"  # emulator: twin hil's (twin.emulators.iq)
    device_index: int = 0  # rtlsdr: which dongle (or serial_number)
    serial_number: str | None = None
    sample_rate_hz: float = 2.4e6
    gain_db: float | None = None  # None: the tuner's AGC
    ppm: int = 0  # the dongle's oscillator correction
    calibration_db: float = 0.0  # dBm = dBFS + this: calibrate against a reference tag
    recording: str | None = None  # sigmf: the recording to replay (relative to the rig file)
    record_to: str | None = None  # write every listening window to this SigMF recording

    def validate(self) -> None:
        if self.transport == "serial" and not self.port:
            raise FieldError("port", "a serial receiver needs a port")
        if self.transport == "sdr" and self.sdr_source == "sigmf" and not self.recording:
            raise FieldError("recording", "a sigmf source needs a recording to replay")
        if self.transport == "sdr" and self.sdr_source == "emulator" and self.recording not in (None, EMULATOR) \
                and not str(self.recording).startswith("emulator:"):
            raise FieldError("recording", "an emulator source is twin hil's: leave recording out")
        low = 20e3 if self.sdr_source == "emulator" else 200e3  # the emulator may save CPU at a lower rate
        if not low <= self.sample_rate_hz <= 3.2e6:
            raise FieldError("sample_rate_hz", f"must be within {low / 1e6:g}-3.2 MS/s, not {self.sample_rate_hz:g}")
        if self.address is not None:
            _address(self.address, "address")
        if self.silence_s <= 0:
            raise FieldError("silence_s", "must be positive")


@dataclass
class GpsRig:
    """Position fixes: gpsd (JSON over TCP), NMEA from a serial port, or the vehicle."""

    source: Literal["gpsd", "nmea", "vehicle"] = "gpsd"
    gpsd: str = "127.0.0.1:2947"
    device: str | None = None  # gpsd: only this device's reports; nmea: the serial port
    baud: int = 9600
    stale_s: float = 3.0  # no fix report this long: no fix

    def validate(self) -> None:
        _address(self.gpsd, "gpsd")
        if self.source == "nmea" and not self.device:
            raise FieldError("device", "an NMEA GPS needs a serial device")
        if self.stale_s <= 0:
            raise FieldError("stale_s", "must be positive")


@dataclass
class BatteryRig:
    """Battery telemetry from the vehicle (BATTERY_STATUS, SYS_STATUS)."""

    source: Literal["vehicle"] = "vehicle"
    capacity_wh: float = 500.0  # for energy used when the autopilot reports none
    cells_series: int = 4
    empty_soc: float = 0.05

    def validate(self) -> None:
        if self.capacity_wh <= 0:
            raise FieldError("capacity_wh", "must be positive")


@dataclass
class RadioRig:
    """Robot-to-robot and robot-to-base messages as UDP datagrams (wifi)."""

    transport: Literal["udp"] = "udp"
    address: str = "127.0.0.1:0"  # where we listen; 'emulator' under twin hil
    peers: dict[str, str] = field(default_factory=dict)  # name -> HOST:PORT

    def validate(self) -> None:
        _address(self.address, "address")
        for name, addr in self.peers.items():
            _address(addr, f"peers.{name}")


@dataclass
class RobotRig:
    name: str  # a robot of the scenario
    vehicle: VehicleRig
    servo: ServoRig
    receiver: ReceiverRig = field(default_factory=ReceiverRig)
    gps: GpsRig = field(default_factory=GpsRig)
    battery: BatteryRig = field(default_factory=BatteryRig)
    radio: RadioRig = field(default_factory=RadioRig)


@dataclass
class Rig:
    robots: list[RobotRig]
    name: str = "rig"
    description: str = ""
    time_factor: float = 1.0  # wall seconds per mission second: 1 on real hardware
    poll_wall_s: float = 0.002  # how often the SimPy loop drains the I/O queue (wall s)
    source: str = field(default="<memory>", init=False, compare=False)

    def validate(self) -> None:
        if not self.robots:
            raise FieldError("robots", "at least one robot is needed")
        if self.time_factor <= 0:
            raise FieldError("time_factor", "must be positive")
        names = [r.name for r in self.robots]
        for i, n in enumerate(names):
            if n in names[:i]:
                raise FieldError(f"robots[{i}].name", f"duplicate robot {n!r}")

    @property
    def base_dir(self) -> Path:
        return Path(self.source).resolve().parent if self.source not in ("<memory>", "<string>") else Path.cwd()

    def robot(self, name: str) -> RobotRig:
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(name)

    def uses_emulator(self) -> list[str]:
        """Paths of fields set to 'emulator' (an SDR source given its HIL token is served)."""
        out = []
        for i, r in enumerate(self.robots):
            for dev in ("vehicle", "servo", "receiver", "gps", "radio"):
                cfg = getattr(r, dev)
                for f in dataclasses.fields(cfg):
                    v = getattr(cfg, f.name)
                    if f.name == "sdr_source" and str(getattr(cfg, "recording", "")).startswith("emulator:"):
                        continue
                    if v == EMULATOR or (isinstance(v, dict) and EMULATOR in v.values()):
                        out.append(f"robots[{i}].{dev}.{f.name}")
        return out


def load_rig_text(text: str, file: str = "<string>") -> Rig:
    tree, lines = load_located(text, file)
    if not isinstance(tree, dict):
        raise RigError(file, 1, "", "a rig file must be a mapping")
    builder = Builder(file, lines)
    rig: Rig = builder.build_dataclass(Rig, tree, ())
    rig.source = file
    return rig


def load_rig(path: str | Path) -> Rig:
    """Read and check a rig file (``RigError`` on any problem, one line)."""
    return load_rig_text(read_yaml_file(path), str(path))


def check_against(rig: Rig, scenario: Any) -> None:
    """Every scenario robot needs a rig entry (and no rig robot is unknown)."""
    names = {r.name for r in scenario.robots}
    for i, r in enumerate(rig.robots):
        if r.name not in names:
            raise RigError(rig.source, "-", f"robots[{i}].name", f"scenario {scenario.name!r} has no robot {r.name!r}")
    missing = names - {r.name for r in rig.robots}
    if missing:
        raise RigError(rig.source, "-", "robots", f"no device entry for robot(s) {', '.join(sorted(missing))}")


def with_endpoints(rig: Rig, endpoints: dict[str, dict[str, Any]]) -> Rig:
    """A copy of ``rig`` whose 'emulator' fields take the emulators' real endpoints:
    ``endpoints[robot][f"{device}.{field}"] = value``."""
    new = dataclasses.replace(rig, robots=[])
    new.source = rig.source
    for r in rig.robots:
        ep = endpoints.get(r.name, {})
        devs = {}
        for dev in ("vehicle", "servo", "receiver", "gps", "battery", "radio"):
            cfg = getattr(r, dev)
            changes = {}
            for f in dataclasses.fields(cfg):
                key = f"{dev}.{f.name}"
                v = getattr(cfg, f.name)
                if key in ep and (v == EMULATOR or isinstance(v, dict) or v is None):
                    changes[f.name] = ep[key]
            devs[dev] = dataclasses.replace(cfg, **changes) if changes else cfg
        new.robots.append(dataclasses.replace(r, **devs))
    return new
