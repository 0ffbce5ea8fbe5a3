"""The bearing procedure: sweep the loop, listen at each step, fit, return the bearing.

Controller-side code over the device interfaces only (``twin.devices``), so it runs
unchanged against the simulated devices and the real servo and analyser. Thesis ch 2:
"rotating the antenna to find the orientation which corresponds to the maximum RSSI. We
typically sample every 15 deg. [...] we fit a polynomial to the samples and solve for the
bearing of maximum signal strength"; a reliable bearing takes about 1-2 minutes; the
antenna is symmetric, so z + pi is an equally valid bearing (5.1).

The sweep: from the servo limit nearest the antenna to the other (cable wrap), every
``step_deg``; at each angle a ``dwell_s`` listen on the tag's frequency (3 s: about 3.3
pulses at 1.1 Hz). Each angle's sample is the mean (dB) of its pulses, at world angle
heading + servo angle (the heading read as each dwell starts); an angle
with fewer than ``min_pulses`` (2) pulses counts as unheard, so that the receiver's
spurious pulses (interference) cannot make a bearing on their own.

The fit (``fit="poly"``, default): the loop's pattern has period pi, so the samples are
folded onto the axis (z and z + pi measure the same line). Starting from the strongest
orientation (``anchor="smooth"``: the sample whose neighbours within 1.5 steps on the
same lobe have the highest mean, so one lucky pulse cannot choose), a quadratic in angle
is fitted by least squares to the folded samples within ``fit_half_width_deg`` of it
(52.5 deg: three steps either side on both lobes, 14 samples; at least 2.5 steps for
coarse steps), with one intercept per lobe (a front/back ratio offsets the lobes), and
re-centred once on its vertex: the vertex is the bearing axis. ``z_rad`` is the end of
the axis with the higher intercept (meaningful only with a front/back ratio), and
``z_twin_rad = z + pi``. ``fit="trig"``: least squares of the first harmonic of 2 theta
(the figure-eight) over all heard samples; ``fit="max"``: the strongest sample, no fit.
The quadratic's own error on an exact loop pattern sampled every 15 deg is < 0.4 deg.

Never a made-up bearing: a sweep that hears nothing, too few angles (``min_angles``), a
flat pattern (peak less than ``min_contrast_db`` above the weakest angle, an unheard angle
counting as the noise floor), a fit without a maximum, or a weak peak (fitted peak less
than ``min_snr_db`` = 12 dB above the noise floor, i.e. 6 dB over the detection
threshold: below that the pattern's flanks drop under the threshold and the fit runs on
a censored, noise-dominated lobe; these bearings made the error's tails heavy) returns
``ok=False`` with the reason and ``z_rad=None``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from twin.devices import DeviceError, DwellScan, Pose, Robot
from twin.physics.servo import sweep_angles

TWO_PI = 2.0 * math.pi


def _wrap(a: float, period: float = TWO_PI) -> float:
    """Wrap to [-period/2, period/2)."""
    return a - period * math.floor(a / period + 0.5)


@dataclass(frozen=True)
class BearingParams:
    step_deg: float = 15.0  # thesis ch 2
    dwell_s: float = 3.0  # per angle; 24 x 3.03 s + 23 x 0.75 s servo = 90 s a bearing
    min_pulses: int = 2  # pulses an angle needs to count as heard (a lone one may be interference)
    min_angles: int = 6  # heard angles a sweep needs
    min_contrast_db: float = 4.0  # strongest minus weakest angle
    min_snr_db: float = 12.0  # fitted peak above the noise floor
    fit: str = "poly"  # "poly" | "trig" | "max"
    poly_degree: int = 2
    fit_half_width_deg: float = 52.5
    fold: bool = True  # use the loop's pi symmetry in the fit
    aggregate: str = "mean"  # per angle: "mean" or "max" of the pulses' dB
    anchor: str = "smooth"  # where the local fit starts: "smooth", "max" or "trig"

    def __post_init__(self) -> None:
        if self.fit not in ("poly", "trig", "max"):
            raise ValueError(f"fit must be 'poly', 'trig' or 'max', not {self.fit!r}")
        if self.anchor not in ("smooth", "max", "trig"):
            raise ValueError(f"anchor must be 'smooth', 'max' or 'trig', not {self.anchor!r}")
        if self.aggregate not in ("mean", "max"):
            raise ValueError(f"aggregate must be 'mean' or 'max', not {self.aggregate!r}")
        if self.step_deg <= 0 or self.dwell_s <= 0:
            raise ValueError("step_deg and dwell_s must be positive")

    @classmethod
    def for_robot(cls, robot_config) -> "BearingParams":
        """The procedure a robot's scenario entry asks for: its servo step and its
        receiver's dwell per step (``receiver.dwell_s``; the default when unset)."""
        dwell = robot_config.receiver.dwell_s
        return cls(step_deg=robot_config.servo.step_deg, dwell_s=cls.dwell_s if dwell is None else dwell)


@dataclass(slots=True)
class BearingSample:  # a plain record (24 a sweep): a frozen init costs twice as much
    angle_world_rad: float  # loop-plane world angle (heading + servo)
    servo_rad: float
    rssi_dbm: float  # nan when the angle heard fewer than min_pulses
    n_pulses: int
    t_s: float  # start of the dwell


@dataclass(frozen=True)
class BearingResult:
    ok: bool
    reason: str  # "" when ok
    z_rad: float | None  # world frame, wrapped to [-pi, pi); None when not ok
    z_twin_rad: float | None  # z + pi, wrapped: equally valid for a symmetric loop
    samples: tuple[BearingSample, ...]
    sensor_pose: Pose  # the pose at the start of the sweep
    t_start_s: float
    duration_s: float
    peak_rssi_dbm: float | None
    frequency_mhz: float = 0.0
    noise_floor_dbm: float | None = None

    def as_measurement(self, sigma_rad: float = math.pi / 12.0):
        """The bearing as ``twin.estimation.measurement.Bearing`` (ambiguous), for estimators."""
        if not self.ok:
            raise ValueError(f"failed bearing has no measurement: {self.reason}")
        from twin.estimation.measurement import Bearing

        return Bearing(self.z_rad, self.sensor_pose.x_m, self.sensor_pose.y_m, sigma_rad, ambiguous=True)


@dataclass(frozen=True)
class FitResult:
    z_rad: float | None
    peak_dbm: float | None
    reason: str = ""


def _poly_peak(d: np.ndarray, r: np.ndarray, lobe: np.ndarray, degree: int, half_width: float):
    """Least-squares polynomial in ``d`` (rad) with one intercept per lobe (``lobe`` 0 or 1:
    the two ends of the loop's axis may differ by the front/back ratio). Returns the
    vertex offset, the polynomial's rise there, the intercept of each lobe, and a reason
    when there is no maximum."""
    n_orient = len(set(d.round(6).tolist()))  # distinct orientations (np.unique's count, without its overhead)
    if n_orient < degree + 1:
        return None, None, None, f"{n_orient} orientations in the fit window, need {degree + 1}"
    on = set(lobe.tolist())
    lobes = [k for k in (0, 1) if k in on]
    A = np.empty((len(d), degree + len(lobes)))
    for j, k in enumerate(range(degree, 0, -1)):
        A[:, j] = d**k
    for j, k in enumerate(lobes, degree):
        A[:, j] = lobe == k
    coef = np.linalg.lstsq(A, r, rcond=None)[0].tolist()
    c = coef[:degree] + [0.0]  # highest power first, no constant
    intercepts = dict(zip(lobes, coef[degree:]))
    if degree == 2:
        if c[0] > -1e-9:
            return None, None, None, "fitted polynomial has no maximum (flat or convex peak)"

        v = -c[1] / (2.0 * c[0])
        if abs(v) > half_width:
            return None, None, None, "fitted maximum outside the fit window"
    else:
        roots = np.roots(np.polyder(c))
        cand = [x.real for x in roots if abs(x.imag) < 1e-9 and abs(x.real) <= half_width
                and np.polyval(np.polyder(c, 2), x.real) < 0]
        if not cand:
            return None, None, None, "fitted polynomial has no maximum inside the fit window"
        v = max(cand, key=lambda x: np.polyval(c, x))
    v, rise = float(v), 0.0
    for ck in c:  # np.polyval's Horner steps, in floats
        rise = rise * v + ck
    return v, rise, intercepts, ""


def fit_anchor(angles_rad, rssi_dbm, params: BearingParams = BearingParams()) -> float | None:
    """The angle (world, rad) a "poly" fit first centres its window on, by ``anchor``:
    "smooth", the heard angle of the strongest mean over +-1.5 steps of the same lobe;
    "max", the strongest sample; "trig", the peak of the two-harmonic fit (None if flat).
    Heard samples only (no nan)."""
    a = np.asarray(angles_rad, dtype=float)
    r = np.asarray(rssi_dbm, dtype=float)
    if params.anchor == "trig":
        return fit_bearing(a, r, replace(params, fit="trig")).z_rad
    reach = 1.5 * math.radians(params.step_deg) if params.anchor == "smooth" else 1e-9
    near = np.abs(((a[:, None] - a[None, :]) + math.pi) % TWO_PI - math.pi) <= reach + 1e-9
    return float(a[int(((near * r[None, :]).sum(axis=1) / near.sum(axis=1)).argmax())])


def fit_bearing(angles_rad, rssi_dbm, params: BearingParams = BearingParams()) -> FitResult:
    """Bearing (world, rad) of maximum signal from heard samples (angles, dB); nan = unheard."""
    a = np.asarray(angles_rad, dtype=float)
    r = np.asarray(rssi_dbm, dtype=float)
    ok = np.isfinite(r)
    a, r = a[ok], r[ok]
    if a.size == 0:
        return FitResult(None, None, "nothing heard")
    period = math.pi if params.fold else TWO_PI
    if params.fit == "max":
        i = int(np.argmax(r))
        return FitResult(_wrap(a[i]), float(r[i]))
    if params.fit == "trig":
        cols = [np.ones_like(a), np.cos(2 * a), np.sin(2 * a)]
        if not params.fold:
            cols += [np.cos(a), np.sin(a)]
        A = np.stack(cols, axis=1)
        if a.size < A.shape[1] + 1:
            return FitResult(None, None, f"{a.size} samples for a {A.shape[1]}-term fit")
        coef = np.linalg.lstsq(A, r, rcond=None)[0]
        grid = np.linspace(-math.pi, math.pi, 1440, endpoint=False)
        g = [np.ones_like(grid), np.cos(2 * grid), np.sin(2 * grid)]
        if not params.fold:
            g += [np.cos(grid), np.sin(grid)]
        vals = np.stack(g, axis=1) @ coef
        i = int(np.argmax(vals))
        if coef[1] ** 2 + coef[2] ** 2 < 1e-12:
            return FitResult(None, None, "fitted pattern is flat")
        return FitResult(_wrap(float(grid[i])), float(vals[i]))
    # poly: local polynomial around the strongest (folded) orientation
    half = math.radians(max(params.fit_half_width_deg, 2.5 * params.step_deg))
    anchor = fit_anchor(a, r, params)
    if anchor is None:
        return FitResult(None, None, "fitted pattern is flat")
    rise = intercepts = None
    for _ in range(2):
        d = (a - anchor + period / 2) % period - period / 2
        sel = np.abs(d) <= half + 1e-9
        back = (np.abs((a - anchor + math.pi) % TWO_PI - math.pi) > math.pi / 2).astype(int)
        v, rise, intercepts, why = _poly_peak(d[sel], r[sel], back[sel], params.poly_degree, half)
        if v is None:
            return FitResult(None, None, why)
        anchor += v
    axis = anchor
    front, back_level = intercepts.get(0, -math.inf), intercepts.get(1, -math.inf)
    if back_level > front:  # the stronger end of the axis (meaningful with a front/back ratio)
        axis += math.pi
    peak = max(front, back_level) + rise
    return FitResult(_wrap(axis), peak)


def measure_bearing(env, robot: Robot, frequency_mhz: float, params: BearingParams = BearingParams(),
                    on_sample=None):
    """SimPy process: one bearing on ``frequency_mhz``. Use as
    ``result = yield env.process(measure_bearing(env, robot, f, params))``; value: BearingResult.
    A device call that fails (``DeviceError``: servo stall, silent receiver, timeout) ends
    the sweep with a failed bearing whose reason is the error. ``on_sample(sample)`` is
    called as each angle's sample is taken (the journal writes it then); the dwells go
    through ``receiver.scan``, so a receiver that computes a sweep's pulses together (the
    simulated one) gives its samples, in order, when the sweep is over."""
    t_start = env.now
    pose0 = robot.vehicle.pose()
    servo = robot.servo
    angles = sweep_angles(servo.angle(), servo.min_angle_rad, servo.max_angle_rad, math.radians(params.step_deg))
    scan_of = getattr(robot.receiver, "scan", None)  # duck-typed receivers without one go dwell by dwell
    scan = scan_of(frequency_mhz, params.dwell_s) if scan_of is not None else DwellScan(
        robot.receiver, frequency_mhz, params.dwell_s)
    samples: list[BearingSample] = []
    waiting: list = []  # steps whose Listening the scan gives later (or that follow one)
    floor = [None]

    def take(servo_rad: float, heading: float, t_dwell: float, listening) -> None:
        floor[0] = listening.noise_floor_dbm
        vals = [p.rssi_dbm for p in listening.pulses]
        if vals and len(vals) >= params.min_pulses:
            rssi = sum(vals) / len(vals) if params.aggregate == "mean" else max(vals)
        else:
            rssi = math.nan
        samples.append(BearingSample(_wrap(heading + servo_rad), servo_rad, float(rssi), len(vals), t_dwell))
        if on_sample is not None:
            on_sample(samples[-1])

    failed = None
    for target in angles:
        try:
            reached = yield servo.rotate_to(target)
        except DeviceError as exc:
            failed = exc
            break
        servo_rad = float(reached) if reached is not None else servo.angle()
        heading = robot.vehicle.pose().heading_rad  # once per step: a boat yaws during a sweep
        t_dwell = env.now
        try:
            listening = yield scan.listen()
        except DeviceError as exc:
            failed = exc
            break
        if listening is None or waiting:
            waiting.append((servo_rad, heading, t_dwell, listening))
        else:
            take(servo_rad, heading, t_dwell, listening)
    later = iter(scan.results())
    for servo_rad, heading, t_dwell, listening in waiting:
        take(servo_rad, heading, t_dwell, next(later) if listening is None else listening)
    if failed is not None:
        return _device_failed(failed, samples, pose0, t_start, env.now - t_start, frequency_mhz, floor[0])
    return _conclude(samples, pose0, t_start, env.now - t_start, frequency_mhz, floor[0], params)


def _device_failed(exc, samples, pose0, t_start, duration, frequency_mhz, floor) -> BearingResult:
    heard = [s.rssi_dbm for s in samples if math.isfinite(s.rssi_dbm)]
    return BearingResult(False, f"{type(exc).__name__}: {exc}", None, None, tuple(samples), pose0, t_start,
                         duration, max(heard) if heard else None, frequency_mhz, floor)


def _conclude(samples, pose0, t_start, duration, frequency_mhz, floor, params) -> BearingResult:
    def fail(reason: str) -> BearingResult:
        return BearingResult(False, reason, None, None, tuple(samples), pose0, t_start, duration,
                             peak, frequency_mhz, floor)

    rssi = [s.rssi_dbm for s in samples]
    heard = [v for v in rssi if math.isfinite(v)]  # floats: max and min as numpy's
    peak = max(heard) if heard else None
    n_pulses = sum([s.n_pulses for s in samples])
    if n_pulses == 0:
        return fail(f"no pulses heard: {frequency_mhz:.4f} MHz")
    if len(heard) < params.min_angles:
        return fail(f"too few angles heard: {len(heard)} of {len(samples)} (need {params.min_angles})")
    weakest = min(heard)
    if len(heard) < len(rssi) and floor is not None:
        weakest = min(weakest, floor)  # an unheard angle was below the detection threshold
    contrast = peak - weakest
    if contrast < params.min_contrast_db:
        return fail(f"flat sweep: {contrast:.1f} dB from weakest to strongest angle (need {params.min_contrast_db:g})")
    fit = fit_bearing([s.angle_world_rad for s in samples], rssi, params)
    if fit.z_rad is None:
        return fail(f"fit failed: {fit.reason}")
    if floor is not None and fit.peak_dbm - floor < params.min_snr_db:
        return fail(f"weak peak: {fit.peak_dbm - floor:.1f} dB above the noise floor (need {params.min_snr_db:g})")
    return BearingResult(True, "", fit.z_rad, _wrap(fit.z_rad + math.pi), tuple(samples), pose0, t_start,
                         duration, fit.peak_dbm, frequency_mhz, floor)


__all__ = ["BearingParams", "BearingResult", "BearingSample", "FitResult", "fit_bearing", "measure_bearing"]
