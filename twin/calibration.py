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
(sigma grows to ~20 deg at 6 dB receiver noise, ~18 deg at 1.8 s dwell).

Failures (weak peak, flat, no maximum, too few angles heard) depend on the tags' depth and
the range, so the rate is only meaningful with both: with ``default_tags`` (1 m deep) at
10-60 m about 6 % of bearings are refused (seed 0, 300 bearings: 2 % at 10-30 m, 9 % at
30-60 m); with the default scenario's tags (0.8-4.5 m deep; a 4.5 m tag is heard to about
30 m) at 10-60 m, about 25 % (7 % at 10-30 m, 41 % at 30-60 m), which is what
``twin calibrate scenarios/default.yaml`` reports. The refused ones are those that would
have made the tails heavy.

What the estimator sees differs from the sensor's own error: it gets the bearing with the
pose the robot reports (GPS, 2.5 m per axis, and compass), and the mission measures from
wherever beta-cautious sends it (default scenario: 3-85 m, median about 18 m, 13 % under
10 m, where 2.5 m of position error alone is ~15 deg). ``setup_from_scenario(...,
as_seen=True)`` adds the GPS error to the reported pose, ``mission_stations`` gives the
(tag, range) pairs a mission measured from, and ``CalibrationResult.seen_errors_deg`` the
error against the reported pose: at the default scenario's mission ranges sigma is about
20 deg (about 30 deg under 10 m) and about 5 % are refused (ranges over 60 m mostly are).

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
from twin.devices import DwellScan, GotoResult, Listening, Pose, Pulse, Robot
from twin.physics.antenna import LoopAntenna
from twin.physics.propagation import DEFAULT_TX_POWER_DBM, Propagation
from twin.physics.radio import TagRadio, listen
from twin.physics.receiver import ReceiverModel
from twin.physics.servo import ServoModel
from twin.rng import stream, stream_seed


class StationVehicle:
    """A robot holding station: ``place`` moves it (between trials); ``pose`` reports the
    position plus ``position_error(t) -> (ex, ey, fix)`` (a GPS model, e.g.
    ``twin.physics.gps.GpsErrorModel.sample``; None: the true position) and the heading
    plus ``heading_error(t)`` (a compass model, ``GpsErrorModel.heading_error``; None: a
    perfect compass)."""

    def __init__(self, env: simpy.Environment, x_m=0.0, y_m=0.0, heading_rad=0.0, heading_error=None,
                 position_error=None) -> None:
        self.env = env
        self.heading_error = heading_error
        self.position_error = position_error
        self.place(x_m, y_m, heading_rad)

    def place(self, x_m: float, y_m: float, heading_rad: float) -> None:
        self.true_xy = np.array([x_m, y_m], dtype=float)
        self.true_heading_rad = float(heading_rad)

    def pose(self) -> Pose:
        h = self.true_heading_rad
        x, y, fix = float(self.true_xy[0]), float(self.true_xy[1]), True
        if self.position_error is not None:
            ex, ey, fix = self.position_error(self.env.now)
            x, y = x + ex, y + ey
        if self.heading_error is not None:
            h += self.heading_error(self.env.now)
        return Pose(x, y, h, self.env.now, fix)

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

    def scan(self, frequency_mhz: float, dwell_s: float) -> DwellScan:
        """``twin.devices.Receiver.scan`` dwell by dwell: its draws come from one generator in call order."""
        return DwellScan(self, frequency_mhz, dwell_s)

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
    gps_sigma_m: float = 0.0  # GPS error of the reported pose per axis (Gauss-Markov); 0: true position
    gps_tau_s: float = 60.0
    # (tag index, range m) pairs to draw stations from, with replacement (e.g. where a
    # mission measured from: ``mission_stations``); None: round robin, uniform ranges
    stations: tuple[tuple[int, float], ...] | None = None
    seed: int = 0


RANGE_BINS_M = (0.0, 10.0, 30.0, 60.0, math.inf)


def _axis_error_deg(z_rad: float, truth_rad: float) -> float:
    return math.degrees((z_rad - truth_rad + math.pi / 2) % math.pi - math.pi / 2)


@dataclass
class CalibrationResult:
    setup: CalibrationSetup
    results: list[BearingResult]
    true_bearing_rad: list[float]
    range_m: list[float]
    tag_xy_m: list[tuple[float, float]] = field(default_factory=list)

    @property
    def ok(self) -> np.ndarray:
        return np.array([r.ok for r in self.results], dtype=bool)

    @property
    def errors_deg(self) -> np.ndarray:
        """Axis error of each successful bearing against the true direction from the true
        position (the sensor's own error, Fig 3.3), deg in [-90, 90)."""
        return np.array([_axis_error_deg(r.z_rad, t) for r, t in zip(self.results, self.true_bearing_rad) if r.ok])

    @property
    def seen_errors_deg(self) -> np.ndarray:
        """Axis error of each successful bearing against the direction from the pose it
        reports (GPS position, compass heading) to the tag: what an estimator sees,
        deg in [-90, 90)."""
        return np.array([_axis_error_deg(r.z_rad, math.atan2(ty - r.sensor_pose.y_m, tx - r.sensor_pose.x_m))
                         for r, (tx, ty) in zip(self.results, self.tag_xy_m) if r.ok])

    @property
    def durations_s(self) -> np.ndarray:
        return np.array([r.duration_s for r in self.results])

    def summary(self, seen: bool = False) -> dict:
        """The figures (``seen``: errors against the reported pose, else the true one)."""
        from scipy import stats

        e = self.seen_errors_deg if seen else self.errors_deg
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
        out["error_against"] = "reported pose (GPS, compass)" if seen else "true position"
        out["range_m"] = _quantiles(self.range_m)
        out["by_range"] = self._by_range(e)
        out["setup"] = _setup_dict(self.setup)
        return out

    def _by_range(self, e: np.ndarray) -> list[dict]:
        """Per range bin (``RANGE_BINS_M``): bearings, failure rate, error sigma."""
        r = np.asarray(self.range_m, dtype=float)
        ok = self.ok
        r_ok = r[ok]
        rows = []
        for lo, hi in zip(RANGE_BINS_M[:-1], RANGE_BINS_M[1:]):
            inb = (r >= lo) & (r < hi)
            if not inb.any():
                continue
            eb = e[(r_ok >= lo) & (r_ok < hi)]
            rows.append({"min_m": lo, "max_m": None if math.isinf(hi) else hi, "trials": int(inb.sum()),
                         "failure_rate": float(np.mean(~ok[inb])),
                         "error_sigma_deg": float(eb.std(ddof=1)) if eb.size > 1 else None})
        return rows


def _quantiles(x) -> dict | None:
    x = np.asarray(x, dtype=float)
    if not x.size:
        return None
    q = np.percentile(x, [0, 10, 50, 90, 100])
    return {"min": float(q[0]), "p10": float(q[1]), "median": float(q[2]), "p90": float(q[3]), "max": float(q[4])}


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
        compass = gps = None
        if setup.compass_sigma_deg > 0 or setup.compass_bias_sigma_deg > 0 or setup.gps_sigma_m > 0:
            from twin.physics.gps import GpsErrorModel

            model = GpsErrorModel(stream(setup.seed, "calibration", "compass"), dropout_rate_per_h=0.0,
                                  sigma_m=setup.gps_sigma_m, tau_s=setup.gps_tau_s,
                                  heading_sigma_rad=math.radians(setup.compass_sigma_deg),
                                  heading_bias_sigma_rad=math.radians(setup.compass_bias_sigma_deg))
            compass = model.heading_error
            gps = model.sample if setup.gps_sigma_m > 0 else None
        self.vehicle = StationVehicle(env, heading_error=compass, position_error=gps)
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
    range uniform in [min_range_m, max_range_m] (or (tag, range) drawn from
    ``setup.stations``), bearing and heading uniform on the circle, ``repeats`` bearings
    per station."""
    setup = setup or CalibrationSetup()
    h = Harness(setup)
    place_rng = stream(setup.seed, "calibration", "stations")
    results: list[BearingResult] = []
    truths: list[float] = []
    ranges: list[float] = []
    tag_xy: list[tuple[float, float]] = []
    k = 0
    r = phi = heading = 0.0
    for i in range(trials):
        if i % setup.repeats == 0:
            if setup.stations:
                k, r = setup.stations[int(place_rng.integers(len(setup.stations)))]
            else:
                k = (i // setup.repeats) % len(setup.tags)
                r = place_rng.uniform(setup.min_range_m, setup.max_range_m)
            phi = place_rng.uniform(-math.pi, math.pi)  # bearing robot -> tag
            heading = place_rng.uniform(-math.pi, math.pi)
        tag = setup.tags[k]
        results.append(h.bearing(tag.xy_m[0] - r * math.cos(phi), tag.xy_m[1] - r * math.sin(phi), heading, k))
        truths.append(phi)
        ranges.append(r)
        tag_xy.append(tag.xy_m)
    return CalibrationResult(setup, results, truths, ranges, tag_xy)


def mission_stations(scenario, runs: int = 1) -> tuple[tuple[tuple[int, float], ...], list[dict]]:
    """Where the scenario's mission takes its bearings: run it ``runs`` times (the
    scenario's seed, then ``twin.sweep.run_seed`` seeds) and return the (tag index, true
    range m) of every bearing, failed ones too, with the bearings and their truth
    (``twin.truth``)."""
    import copy

    from twin.sweep import run_seed
    from twin.truth import run_with_truth

    index = {t.name: i for i, t in enumerate(scenario.tags)}
    bearings: list[dict] = []
    for i in range(runs):
        sc = copy.deepcopy(scenario)
        sc.seed = scenario.seed if i == 0 else run_seed(scenario.seed, i)
        bearings += run_with_truth(sc)[1]
    return tuple((index[b["tag"]], b["true_range_m"]) for b in bearings), bearings


def mission_figures(bearings: list[dict]) -> dict:
    """What a mission's own bearings were (``twin.truth`` records): count, failure rate,
    ranges, and the axis error against the true position and against the reported pose."""
    ok = [b for b in bearings if b["ok"]]
    true_e = np.degrees([b["axis_error_true_rad"] for b in ok])
    seen_e = np.degrees([b["axis_error_seen_rad"] for b in ok])
    return {
        "bearings": len(bearings), "failed": len(bearings) - len(ok),
        "failure_rate": (len(bearings) - len(ok)) / len(bearings) if bearings else None,
        "range_m": _quantiles([b["true_range_m"] for b in bearings]),
        "under_10_m": float(np.mean([b["true_range_m"] < 10.0 for b in bearings])) if bearings else None,
        "error_sigma_true_deg": float(true_e.std(ddof=1)) if true_e.size > 1 else None,
        "error_sigma_seen_deg": float(seen_e.std(ddof=1)) if seen_e.size > 1 else None,
        "sensor_error_m_median": float(np.median([b["sensor_error_m"] for b in bearings])) if bearings else None,
    }


def setup_from_scenario(scenario, robot_name: str | None = None, as_seen: bool = False,
                        **overrides) -> CalibrationSetup:
    """A calibration of one robot's radio chain (default: the first robot) on the
    scenario's lake (ice, snow, conductivity) and tags, with the physics objects the world
    builds for that robot (``twin.sim.kinds``) and its compass error (``twin.physics.gps``
    defaults unless the scenario sets ``gps.heading_sigma_deg``). ``as_seen``: the pose
    reported with the robot's GPS position error too (``gps.sigma_m``, ``gps.tau_s``), as
    the estimator gets it. ``overrides`` set fields of the returned setup."""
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
    if as_seen:
        gps = kinds.gps_model(rc, np.random.default_rng(0))
        setup.gps_sigma_m, setup.gps_tau_s = gps.sigma_m, gps.tau_s
    for k, v in overrides.items():
        if not hasattr(setup, k):
            raise AttributeError(f"CalibrationSetup has no field {k!r}")
        setattr(setup, k, v)
    return setup


def procedure_table(setup: CalibrationSetup, steps_deg, dwells_s, trials: int = 200, seen: bool = False) -> list[dict]:
    """The bearing procedure's trade-off: for every servo step x dwell, the same stations
    (same seed) measured with ``setup`` otherwise unchanged. Per row: ``step_deg``,
    ``dwell_s``, ``pulses_per_angle`` (dwell / pulse period of the first tag), the
    median ``duration_s``, ``failure_rate``, ``error_sigma_deg`` and
    ``error_abs_p95_deg`` (``seen``: against the reported pose)."""
    from dataclasses import replace

    period = setup.tags[0].period_s
    rows = []
    for step in steps_deg:
        for dwell in dwells_s:
            res = run_calibration(replace(setup, bearing=replace(setup.bearing, step_deg=float(step),
                                                                  dwell_s=float(dwell))), trials)
            s = res.summary(seen=seen)
            rows.append({"step_deg": float(step), "dwell_s": float(dwell), "pulses_per_angle": dwell / period,
                         "duration_s": s["duration_s"]["median"], "failure_rate": s["failed"] / s["trials"],
                         "error_sigma_deg": s["bearing_error_sigma_deg"],
                         "error_abs_p95_deg": s["bearing_error_abs_p95_deg"]})
    return rows
