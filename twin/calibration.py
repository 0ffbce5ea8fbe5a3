"""Bearing calibration against tags at known positions (thesis Fig 3.3, ch 2), through a
physics-only harness: a SimPy environment, a robot standing at a station, and minimal
simulated servo, receiver and vehicle that compute RSSI from ``twin.physics``.

``run_calibration`` repeats ``measure_bearing`` (the real controller-side procedure) from
stations around the tags, at ranges uniform in ``[min_range_m, max_range_m]``, from all
directions, with random headings, and collects the bearing error (the angle between the
fitted axis and the true bearing, in (-90, 90] deg: z and z + pi are the same
measurement for a symmetric loop) and the time each bearing took.

Where sigma ~ 15 deg comes from (defaults, measured over 10 seeds x 200 bearings at
10-60 m: sigma 14.9 deg, mean +0.2 deg): the site's scattered waves bend the loop pattern
(``twin.physics.antenna``, -7.5 dB, about 12 deg alone; sigma 7 deg without them), and the
RSSI noise of 3-4 pulses per step (3.5 dB fading, 1.5 dB receiver) moves the fitted vertex
(sigma grows to ~20 deg at 6 dB receiver noise, ~18 deg at 1.8 s dwell). Bearings
refused (weak, flat, no maximum) are 5-10%; they are the ones that made the tails heavy.

The harness devices (``HarnessServo``, ``HarnessReceiver``, ``StationVehicle``) follow
``twin.devices`` and keep the physics calls the world's simulated devices make: the
receiver, at the end of each dwell, asks ``twin.physics.radio.listen`` for the window's
pulses with the robot's true position and the loop's true world angle at each pulse.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import simpy

from twin.bearing import BearingParams, BearingResult, measure_bearing
from twin.devices import GotoResult, Listening, Pose, Pulse, Robot
from twin.physics.antenna import LoopAntenna
from twin.physics.propagation import DEFAULT_TX_POWER_DBM, Propagation
from twin.physics.radio import TagRadio, listen
from twin.physics.receiver import ReceiverModel
from twin.physics.servo import ServoModel
from twin.rng import stream, stream_seed


class StationVehicle:
    """A robot holding station: ``place`` moves it (between trials); ``pose`` reports the
    true position and the heading plus ``heading_error(t)`` (a compass model, e.g.
    ``twin.physics.gps.GpsErrorModel.heading_error``; None: a perfect compass)."""

    def __init__(self, env: simpy.Environment, x_m=0.0, y_m=0.0, heading_rad=0.0, heading_error=None) -> None:
        self.env = env
        self.heading_error = heading_error
        self.place(x_m, y_m, heading_rad)

    def place(self, x_m: float, y_m: float, heading_rad: float) -> None:
        self.true_xy = np.array([x_m, y_m], dtype=float)
        self.true_heading_rad = float(heading_rad)

    def pose(self) -> Pose:
        h = self.true_heading_rad
        if self.heading_error is not None:
            h += self.heading_error(self.env.now)
        return Pose(float(self.true_xy[0]), float(self.true_xy[1]), h, self.env.now)

    def goto(self, x_m: float, y_m: float) -> simpy.Event:
        return self.env.timeout(0.0, GotoResult(False, "unreachable"))

    def stop(self) -> simpy.Event:
        return self.env.timeout(0.0)


class HarnessServo:
    """``twin.devices.Servo`` over a ``ServoModel``; keeps its recent motion as knots so
    the receiver can ask where the loop pointed at any pulse time (``angle_at``)."""

    def __init__(self, env: simpy.Environment, model: ServoModel = ServoModel(), angle_rad: float = 0.0) -> None:
        self.env = env
        self.model = model
        self.min_angle_rad = model.min_angle_rad
        self.max_angle_rad = model.max_angle_rad
        a = model.clamp(angle_rad)
        self._knot_t = [-1e300, env.now]
        self._knot_a = [a, a]

    def angle_at(self, t_s):
        return np.interp(t_s, self._knot_t, self._knot_a)

    def angle(self) -> float:
        return float(self.angle_at(self.env.now))

    def rotate_to(self, angle_rad: float) -> simpy.Event:
        a0 = self.angle()
        a1 = self.model.clamp(angle_rad)
        travel = self.model.travel_time(a0, a1)
        if travel > 0:
            now = self.env.now
            self._knot_t += [now, now + travel]
            self._knot_a += [a0, a1]
            if len(self._knot_t) > 16:
                del self._knot_t[1:-8], self._knot_a[1:-8]
        return self.env.timeout(self.model.move_time(a0, a1), value=a1)


class HarnessReceiver:
    """``twin.devices.Receiver``: a listen tunes (``tune_s``), dwells, then reports the
    window's pulses computed by ``twin.physics.radio.listen``."""

    def __init__(self, env: simpy.Environment, model: ReceiverModel, sources, vehicle: StationVehicle,
                 servo: HarnessServo, antenna: LoopAntenna, propagation: Propagation,
                 rng: np.random.Generator) -> None:
        self.env = env
        self.model = model
        self.sources = list(sources)  # (TagRadio, xy, depth_m)
        self.frequencies_mhz = tuple(s[0].frequency_mhz for s in self.sources)
        self.vehicle, self.servo = vehicle, servo
        self.antenna, self.propagation, self.rng = antenna, propagation, rng

    def listen(self, frequency_mhz: float, dwell_s: float) -> simpy.Event:
        return self.env.process(self._listen(frequency_mhz, dwell_s))

    def _listen(self, frequency_mhz: float, dwell_s: float):
        t0, t1 = self.model.window(self.env.now, dwell_s)
        yield self.env.timeout(t1 - self.env.now)
        heading = self.vehicle.true_heading_rad
        t, r = listen(frequency_mhz, t0, t1, self.sources, self.vehicle.true_xy,
                      lambda ts: heading + self.servo.angle_at(ts), self.antenna, self.propagation,
                      self.model, self.rng)
        pulses = tuple(Pulse(float(a), float(b)) for a, b in zip(t, r))
        return Listening(frequency_mhz, t0, dwell_s, pulses, self.model.noise_floor_dbm)


@dataclass(frozen=True)
class CalTag:
    frequency_mhz: float = 48.5
    xy_m: tuple[float, float] = (0.0, 0.0)
    depth_m: float = 1.0
    tx_power_dbm: float = DEFAULT_TX_POWER_DBM
    period_s: float = 1.0 / 1.1
    jitter_s: float = 0.02
    width_s: float = 0.02


def default_tags() -> list[CalTag]:
    """Four tags 1 m deep, 200 m apart (independent surroundings), as the thesis placed
    transmitters at known locations and bearing on them repeatedly (ch 2, Fig 3.3)."""
    return [CalTag(48.1 + 0.1 * i, (200.0 * (i % 2), 200.0 * (i // 2)), 1.0) for i in range(4)]


@dataclass
class CalibrationSetup:
    """Everything a calibration run depends on; defaults are the physics defaults."""

    propagation: Propagation = field(default_factory=Propagation)
    antenna: LoopAntenna = field(default_factory=LoopAntenna)
    receiver: ReceiverModel = field(default_factory=ReceiverModel)
    servo: ServoModel = field(default_factory=ServoModel)
    bearing: BearingParams = field(default_factory=BearingParams)
    tags: list[CalTag] = field(default_factory=lambda: default_tags())
    min_range_m: float = 10.0
    max_range_m: float = 60.0
    repeats: int = 1  # bearings per station
    compass_sigma_deg: float = 0.0  # compass white noise per reading (twin.physics.gps)
    compass_bias_sigma_deg: float = 0.0  # compass bias (Gauss-Markov, 600 s)
    seed: int = 0


@dataclass
class CalibrationResult:
    setup: CalibrationSetup
    results: list[BearingResult]
    true_bearing_rad: list[float]
    range_m: list[float]

    @property
    def ok(self) -> np.ndarray:
        return np.array([r.ok for r in self.results], dtype=bool)

    @property
    def errors_deg(self) -> np.ndarray:
        """Axis error of each successful bearing, deg in [-90, 90)."""
        e = [math.degrees((r.z_rad - t + math.pi / 2) % math.pi - math.pi / 2)
             for r, t in zip(self.results, self.true_bearing_rad) if r.ok]
        return np.array(e)

    @property
    def durations_s(self) -> np.ndarray:
        return np.array([r.duration_s for r in self.results])

    def summary(self) -> dict:
        from scipy import stats

        e = self.errors_deg
        d = self.durations_s
        reasons: dict[str, int] = {}
        for r in self.results:
            if not r.ok:
                key = r.reason.split(":")[0].split(" (")[0]
                reasons[key] = reasons.get(key, 0) + 1
        out = {
            "trials": len(self.results),
            "ok": int(self.ok.sum()),
            "failed": int((~self.ok).sum()),
            "failure_reasons": reasons,
            "bearing_error_mean_deg": float(e.mean()) if e.size else None,
            "bearing_error_sigma_deg": float(e.std(ddof=1)) if e.size > 1 else None,
            "bearing_error_abs_p95_deg": float(np.percentile(np.abs(e), 95)) if e.size else None,
            "normality": None,
            "duration_s": {"min": float(d.min()), "median": float(np.median(d)), "max": float(d.max()),
                           "mean": float(d.mean())} if d.size else None,
        }
        if e.size >= 20:
            k2, p = stats.normaltest(e)
            sw, p_sw = stats.shapiro(e)
            out["normality"] = {"dagostino_k2": float(k2), "dagostino_p": float(p),
                                "shapiro_w": float(sw), "shapiro_p": float(p_sw),
                                "skew": float(stats.skew(e)), "excess_kurtosis": float(stats.kurtosis(e))}
        out["setup"] = _setup_dict(self.setup)
        return out


def _setup_dict(s: CalibrationSetup) -> dict:
    d = asdict(s)
    d["tags"] = [asdict(t) for t in s.tags]
    return d


class Harness:
    """One robot standing at stations near the setup's tags: a SimPy env, the harness
    devices and the tags' radios. ``bearing(x, y, heading, tag_index)`` runs one
    ``measure_bearing`` from there and returns its result."""

    def __init__(self, setup: CalibrationSetup, servo_angle_rad: float = 0.0) -> None:
        self.setup = setup
        self.env = env = simpy.Environment()
        compass = None
        if setup.compass_sigma_deg > 0 or setup.compass_bias_sigma_deg > 0:
            from twin.physics.gps import GpsErrorModel

            compass = GpsErrorModel(stream(setup.seed, "calibration", "compass"), dropout_rate_per_h=0.0,
                                    heading_sigma_rad=math.radians(setup.compass_sigma_deg),
                                    heading_bias_sigma_rad=math.radians(setup.compass_bias_sigma_deg)).heading_error
        self.vehicle = StationVehicle(env, heading_error=compass)
        self.servo = HarnessServo(env, setup.servo, servo_angle_rad)
        self.sources = []
        for i, t in enumerate(setup.tags):
            radio = TagRadio.build(t.frequency_mhz, stream_seed(setup.seed, "tag", i), setup.propagation,
                                   period_s=t.period_s, jitter_s=t.jitter_s, width_s=t.width_s,
                                   tx_power_dbm=t.tx_power_dbm)
            self.sources.append((radio, np.array(t.xy_m, dtype=float), t.depth_m))
        self.receiver = HarnessReceiver(env, setup.receiver, self.sources, self.vehicle, self.servo, setup.antenna,
                                        setup.propagation, stream(setup.seed, "calibration", "receiver"))
        self.robot = Robot("calibration", "boat", self.vehicle, self.servo, self.receiver,
                           gps=None, radio=None, battery=None)  # type: ignore[arg-type]

    def bearing(self, x_m: float, y_m: float, heading_rad: float, tag_index: int = 0,
                params: BearingParams | None = None) -> BearingResult:
        self.vehicle.place(x_m, y_m, heading_rad)
        f = self.setup.tags[tag_index].frequency_mhz
        proc = self.env.process(measure_bearing(self.env, self.robot, f, params or self.setup.bearing))
        self.env.run(until=proc)
        return proc.value


def run_calibration(setup: CalibrationSetup = None, trials: int = 200) -> CalibrationResult:
    """``trials`` bearings from random stations around the setup's tags (round robin):
    range uniform in [min_range_m, max_range_m], bearing and heading uniform on the circle,
    ``repeats`` bearings per station."""
    setup = setup or CalibrationSetup()
    h = Harness(setup)
    place_rng = stream(setup.seed, "calibration", "stations")
    results: list[BearingResult] = []
    truths: list[float] = []
    ranges: list[float] = []
    r = phi = heading = 0.0
    for i in range(trials):
        k = (i // setup.repeats) % len(setup.tags)
        tag = setup.tags[k]
        if i % setup.repeats == 0:
            r = place_rng.uniform(setup.min_range_m, setup.max_range_m)
            phi = place_rng.uniform(-math.pi, math.pi)  # bearing robot -> tag
            heading = place_rng.uniform(-math.pi, math.pi)
        results.append(h.bearing(tag.xy_m[0] - r * math.cos(phi), tag.xy_m[1] - r * math.sin(phi), heading, k))
        truths.append(phi)
        ranges.append(r)
    return CalibrationResult(setup, results, truths, ranges)


def setup_from_scenario(scenario, robot_name: str | None = None, **overrides) -> CalibrationSetup:
    """A calibration of one robot's radio chain (default: the first robot) on the
    scenario's lake (ice, snow, conductivity) and tags, with the physics objects the world
    builds for that robot (``twin.sim.kinds``) and its compass error (``twin.physics.gps``
    defaults unless the scenario sets ``gps.heading_sigma_deg``). ``overrides`` set fields
    of the returned setup."""
    from twin.physics.gps import GpsErrorModel
    from twin.sim import kinds

    rc = scenario.robot(robot_name) if robot_name else scenario.robots[0]
    lake = scenario.lake
    prop = Propagation(ice_m=lake.ice_m, snow_m=lake.snow_m, conductivity_us_cm=lake.water_conductivity_us_cm)
    antenna = kinds.antenna(rc)
    compass = GpsErrorModel(np.random.default_rng(0))
    bearing = BearingParams.for_robot(rc)
    tags = [CalTag(t.frequency_mhz, tuple(t.position), t.depth_m,
                   DEFAULT_TX_POWER_DBM if t.tx_power_dbm is None else t.tx_power_dbm,
                   t.pulse_period_s, t.pulse_jitter_s, t.pulse_width_s) for t in scenario.tags]
    setup = CalibrationSetup(
        propagation=prop, antenna=antenna, receiver=kinds.receiver(rc), servo=kinds.servo(rc), bearing=bearing,
        tags=tags, seed=scenario.seed,
        compass_sigma_deg=(rc.gps.heading_sigma_deg if rc.gps.heading_sigma_deg is not None
                           else math.degrees(compass.heading_sigma_rad)),
        compass_bias_sigma_deg=math.degrees(compass.heading_bias_sigma_rad),
    )
    for k, v in overrides.items():
        if not hasattr(setup, k):
            raise AttributeError(f"CalibrationSetup has no field {k!r}")
        setattr(setup, k, v)
    return setup
