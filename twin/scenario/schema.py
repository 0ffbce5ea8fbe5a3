"""The scenario: typed configuration with the thesis' defaults (chapter 2).

One scenario file is one whole experiment, seed included. Positions are local ENU metres
(x east, y north); ``*_latlon`` alternatives are converted with the lake's ``origin``.
Headings in files are degrees counter-clockwise from east (``heading_deg``).
Fields left at ``None`` take the default of the robot's kind (boat or rover).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from .errors import FieldError

Point = tuple[float, float]

MAX_DOCKED_W = 1000.0  # robots.power.docked_w: more than any robot's whole hotel load


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if value is not None and value <= 0:
            raise FieldError(name, f"must be positive, not {value:g}")


def _non_negative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if value is not None and value < 0:
            raise FieldError(name, f"must not be negative, not {value:g}")


def _fraction(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if value is not None and not 0.0 <= value <= 1.0:
            raise FieldError(name, f"must be between 0 and 1, not {value:g}")


@dataclass
class Origin:
    """Geodetic origin of the local ENU frame, degrees (WGS84)."""

    lat_deg: float
    lon_deg: float

    def validate(self) -> None:
        if not -90 <= self.lat_deg <= 90:
            raise FieldError("lat_deg", f"must be within [-90, 90], not {self.lat_deg:g}")
        if not -180 <= self.lon_deg <= 180:
            raise FieldError("lon_deg", f"must be within [-180, 180], not {self.lon_deg:g}")


@dataclass
class LakeConfig:
    """The lake: outline with islands as holes; season and what the signal passes through."""

    name: str = "lake"
    outline: list[Point] | None = None  # local metres
    outline_latlon: list[Point] | None = None  # [lat, lon] degrees, needs origin
    islands: list[list[Point]] = field(default_factory=list)
    islands_latlon: list[list[Point]] = field(default_factory=list)
    origin: Origin | None = None
    season: Literal["summer", "winter"] = "summer"
    ice_thickness_m: float | None = None  # winter default 0.4 m, summer 0
    snow_thickness_m: float | None = None  # winter default 0.1 m, summer 0
    water_conductivity_us_cm: float = 300.0  # Minnesota hard-water lakes ~200-500 uS/cm

    def validate(self) -> None:
        if (self.outline is None) == (self.outline_latlon is None):
            raise FieldError("outline", "give exactly one of outline (metres) or outline_latlon")
        if self.outline_latlon is not None and self.origin is None:
            # the origin defaults to the outline's first vertex
            pass
        if self.season == "summer" and (self.ice_thickness_m or self.snow_thickness_m):
            raise FieldError("ice_thickness_m", "ice or snow on a summer lake: set season: winter")
        _non_negative(self, "ice_thickness_m", "snow_thickness_m")
        _positive(self, "water_conductivity_us_cm")

    @property
    def ice_m(self) -> float:
        if self.ice_thickness_m is not None:
            return self.ice_thickness_m
        return 0.4 if self.season == "winter" else 0.0

    @property
    def snow_m(self) -> float:
        if self.snow_thickness_m is not None:
            return self.snow_thickness_m
        return 0.1 if self.season == "winter" else 0.0


@dataclass
class MotionConfig:
    """How a tagged fish moves (``twin.physics.fish``): ``fixed``; ``random_walk`` (carp
    cruise slowly); ``drift`` toward the nearest aggregation site; ``diurnal`` between a
    day site and a night site; ``evader`` flees the nearest robot within ``flee_range_m``
    at ``cruise_mps`` (``strategy``: ``away`` from it or ``perpendicular`` to it)."""

    model: Literal["fixed", "random_walk", "drift", "diurnal", "evader"] = "fixed"
    speed_sigma_mps: float = 0.05  # std of the walk's velocity per axis
    step_s: float = 60.0  # velocity redraw interval
    max_speed_mps: float | None = None  # speed cap (None: uncapped)
    sites: list[Point] = field(default_factory=list)  # drift: aggregation sites; diurnal: [day, night]
    cruise_mps: float = 0.05  # drift / diurnal: speed of the pull toward the site
    day_start_h: float = 6.0  # diurnal: hours of simulated time (from t = 0, mod 24)
    night_start_h: float = 18.0
    strategy: Literal["away", "perpendicular"] = "away"  # evader: away from the nearest robot, or across
    flee_range_m: float = 100.0  # evader: reacts to robots within this range (m)

    def validate(self) -> None:
        _positive(self, "step_s", "flee_range_m")
        _non_negative(self, "speed_sigma_mps", "cruise_mps")
        if self.max_speed_mps is not None:
            _positive(self, "max_speed_mps")
        if self.model == "drift" and not self.sites:
            raise FieldError("sites", "drift needs at least one aggregation site [x_m, y_m]")
        if self.model == "diurnal" and len(self.sites) != 2:
            raise FieldError("sites", f"diurnal needs exactly two sites [day, night], not {len(self.sites)}")
        if self.sites and self.model not in ("drift", "diurnal"):
            raise FieldError("sites", f"sites are for the drift and diurnal models, not {self.model}")
        for name in ("day_start_h", "night_start_h"):
            if not 0.0 <= getattr(self, name) < 24.0:
                raise FieldError(name, f"must be within [0, 24) hours, not {getattr(self, name):g}")
        if self.day_start_h >= self.night_start_h:
            raise FieldError("night_start_h", "must be later than day_start_h")


@dataclass
class TagConfig:
    """One VHF tag (ATS-like): uncoded pulses at ~1.1 Hz on its own 48-50 MHz frequency."""

    frequency_mhz: float
    position: Point | None = None
    position_latlon: Point | None = None
    name: str | None = None
    depth_m: float = 1.0
    pulse_period_s: float = 1.0 / 1.1
    pulse_jitter_s: float = 0.02
    pulse_width_s: float = 0.02
    tx_power_dbm: float | None = None  # None: the propagation model's calibrated default
    motion: MotionConfig = field(default_factory=MotionConfig)

    def validate(self) -> None:
        if not 48.0 <= self.frequency_mhz <= 50.0:
            raise FieldError("frequency_mhz", f"must be within 48-50 MHz, not {self.frequency_mhz:g}")
        if (self.position is None) == (self.position_latlon is None):
            raise FieldError("position", "give exactly one of position (metres) or position_latlon")
        _non_negative(self, "depth_m", "pulse_jitter_s")
        _positive(self, "pulse_period_s", "pulse_width_s")
        if self.pulse_jitter_s >= self.pulse_period_s / 2:
            raise FieldError("pulse_jitter_s", "must be less than half the pulse period")


@dataclass
class StartConfig:
    x_m: float | None = None
    y_m: float | None = None
    latlon: Point | None = None
    heading_deg: float = 0.0  # counter-clockwise from east

    def validate(self) -> None:
        if self.latlon is None and (self.x_m is None or self.y_m is None):
            raise FieldError("x_m", "give x_m and y_m, or latlon")
        if self.latlon is not None and (self.x_m is not None or self.y_m is not None):
            raise FieldError("latlon", "give x_m and y_m, or latlon, not both")


@dataclass
class BatteryConfig:
    capacity_wh: float | None = None  # kind default: boat 380 Wh, rover 480 Wh (6 h on the reference mission of twin.physics.battery; the scenarios size theirs for their missions)
    initial_soc: float = 1.0
    cutoff_soc: float = 0.05  # the pack's protection cuts off here: the robot stops
    reserve_soc: float = 0.15  # the executive heads home before spending this
    cells_series: int | None = None  # kind default: boat 4S, rover 7S
    internal_resistance_ohm: float | None = None  # kind default: boat 0.05, rover 0.08 ohm

    def validate(self) -> None:
        _positive(self, "capacity_wh", "cells_series")
        _fraction(self, "initial_soc", "cutoff_soc", "reserve_soc")
        _non_negative(self, "internal_resistance_ohm")
        if self.reserve_soc < self.cutoff_soc:
            raise FieldError("reserve_soc", "must not be below cutoff_soc")


@dataclass
class PowerConfig:
    """Draw per component, watts; None takes the kind's default."""

    computer_w: float | None = None
    receiver_w: float | None = None
    servo_moving_w: float | None = None
    radio_idle_w: float | None = None
    radio_tx_w: float | None = None
    propulsion_w_at_1mps: float | None = None
    docked_w: float = 0.0  # drawn once home and done (0: switched off or on shore power)

    def validate(self) -> None:
        _non_negative(self, *[n for n in self.__dataclass_fields__])
        if self.docked_w > MAX_DOCKED_W:
            raise FieldError("docked_w", f"must be at most {MAX_DOCKED_W:g} W (a robot's hotel load is tens of watts)")


@dataclass
class AntennaConfig:
    front_back_db: float = 0.0  # 0: perfectly symmetric loop, z and z+pi indistinguishable
    null_depth_db: float | None = None
    multipath: float | None = None  # rms amplitude of the scattered waves relative to the direct one (0.42 = -7.5 dB)

    def validate(self) -> None:
        _non_negative(self, "front_back_db", "null_depth_db", "multipath")


@dataclass
class ServoConfig:
    speed_dps: float | None = None
    step_deg: float = 15.0  # thesis ch 2: "we typically sample every 15 degrees"
    settle_s: float | None = None
    min_deg: float | None = None
    max_deg: float | None = None

    def validate(self) -> None:
        _positive(self, "speed_dps", "step_deg")
        _non_negative(self, "settle_s")
        if self.min_deg is not None and self.max_deg is not None and self.min_deg >= self.max_deg:
            raise FieldError("max_deg", "must be greater than min_deg")


@dataclass
class SdrConfig:
    """The simulated SDR of ``receiver.fidelity: iq`` (``twin.sdr.synth.FrontEnd``). The
    rate is reduced from a real dongle's 2.4 MS/s to keep it affordable: the detector's
    1 kHz channels are the same at any rate that holds the tags near the tuned one."""

    sample_rate_hz: float = 100_000.0
    gain_db: float = 30.0
    full_scale_dbm: float = -30.0  # 0 dBFS at 0 dB gain
    ppm: float = 0.0  # oscillator error
    bits: int | None = None  # ADC quantisation (None: clipping only)

    def validate(self) -> None:
        if not 20_000.0 <= self.sample_rate_hz <= 10e6:
            raise FieldError("sample_rate_hz", f"must be within 20 kHz - 10 MHz, not {self.sample_rate_hz:g}")
        if self.bits is not None and not 2 <= self.bits <= 16:
            raise FieldError("bits", f"must be within 2-16, not {self.bits}")
        if abs(self.ppm) > 200:
            raise FieldError("ppm", f"must be within +-200, not {self.ppm:g}")


@dataclass
class ReceiverConfig:
    noise_floor_dbm: float | None = None
    threshold_db: float | None = None  # detection threshold above the noise floor
    rssi_noise_db: float | None = None
    miss_prob: float | None = None
    dwell_s: float | None = None  # per servo step in a bearing sweep
    scan_dwell_s: float | None = None  # per frequency while scanning for detections
    tune_s: float | None = None
    # analytic: RSSI from the receiver model (fast, the default); iq: the SDR's samples
    # synthesized per dwell and run through twin.sdr's pulse detector (slow)
    fidelity: Literal["analytic", "iq"] = "analytic"
    sdr: SdrConfig = field(default_factory=SdrConfig)

    def validate(self) -> None:
        _non_negative(self, "rssi_noise_db", "tune_s", "threshold_db")
        _positive(self, "dwell_s", "scan_dwell_s")
        _fraction(self, "miss_prob")


@dataclass
class GpsConfig:
    sigma_m: float | None = None  # per-axis std of the Gauss-Markov error
    tau_s: float | None = None
    dropout_rate_per_h: float | None = None
    dropout_mean_s: float | None = None
    heading_sigma_deg: float | None = None

    def validate(self) -> None:
        _non_negative(self, "sigma_m", "dropout_rate_per_h", "heading_sigma_deg")
        _positive(self, "tau_s", "dropout_mean_s")


@dataclass
class RobotConfig:
    """A boat (OceanScience QBoat, 2 m, ~1 m/s) or a rover (Clearpath Husky, < 2 m/s)."""

    name: str
    start: StartConfig
    kind: Literal["boat", "rover"] = "boat"
    speed_mps: float = 1.0  # cruise speed: the thesis operates at 1 m/s
    max_speed_mps: float | None = None
    accel_mps2: float | None = None
    turn_rate_dps: float | None = None
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    power: PowerConfig = field(default_factory=PowerConfig)
    antenna: AntennaConfig = field(default_factory=AntennaConfig)
    servo: ServoConfig = field(default_factory=ServoConfig)
    receiver: ReceiverConfig = field(default_factory=ReceiverConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)

    def validate(self) -> None:
        if not self.name or not self.name.replace("_", "").replace("-", "").isalnum():
            raise FieldError("name", f"must be a word of letters, digits, - or _, not {self.name!r}")
        if self.name == "base":
            raise FieldError("name", "'base' is the base station's name")
        _positive(self, "speed_mps", "max_speed_mps", "accel_mps2", "turn_rate_dps")
        if self.max_speed_mps is not None and self.speed_mps > self.max_speed_mps:
            raise FieldError("speed_mps", f"exceeds max_speed_mps ({self.max_speed_mps:g})")


@dataclass
class LinkConfig:
    """A radio link between two robots, or a robot and ``base``."""

    a: str
    b: str
    kind: Literal["wifi", "zigbee", "low_power"] = "wifi"
    range_m: float | None = None
    loss_at_half_range: float | None = None
    loss_at_range: float | None = None
    latency_s: float | None = None
    outage_rate_per_h: float | None = None
    outage_mean_s: float | None = None

    def validate(self) -> None:
        if self.a == self.b:
            raise FieldError("b", "a link needs two different ends")
        _positive(self, "range_m", "outage_mean_s")
        _non_negative(self, "latency_s", "outage_rate_per_h")
        _fraction(self, "loss_at_half_range", "loss_at_range")


@dataclass
class CommsConfig:
    base: Point | None = None  # base station position (metres); default: first robot's start
    report_period_s: float = 60.0  # robots report state and estimates to the base this often
    links: list[LinkConfig] = field(default_factory=list)

    def validate(self) -> None:
        _positive(self, "report_period_s")


@dataclass
class MissionConfig:
    """Which controller runs, with its own parameters (checked by the controller)."""

    controller: str = "scripted"
    duration_s: float = 6 * 3600.0
    precision_m: float = 5.0  # thesis 3.3: localize to within a few metres
    estimator: Literal["batch", "ekf", "mhekf", "gsf"] = "batch"
    params: dict[str, Any] = field(default_factory=dict)
    settings: Any = field(default=None, init=False, compare=False)  # typed params, set by the loader

    def validate(self) -> None:
        _positive(self, "duration_s", "precision_m")


@dataclass
class Scenario:
    lake: LakeConfig
    tags: list[TagConfig]
    robots: list[RobotConfig]
    name: str = "scenario"
    description: str = ""
    seed: int = 0
    comms: CommsConfig = field(default_factory=CommsConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    # set by the loader, not the file
    source: str = field(default="<memory>", init=False, compare=False)

    def validate(self) -> None:
        if not self.robots:
            raise FieldError("robots", "at least one robot is needed")
        if self.seed < 0:
            raise FieldError("seed", "must not be negative")

    def robot(self, name: str) -> RobotConfig:
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(name)
