"""Run a scenario's mission controller over robot device bundles, in any SimPy env.

The same function drives simulated robots (``twin.world``) and real ones
(``hardware.runtime``, in a ``simpy.rt.RealtimeEnvironment``). It knows nothing true:
the controllers report their estimates here, and a summary with truth is built by the
caller that has it. Resuming (``resumed``: a ``twin.record.resume.ResumePoint``): the
context starts with the journal's counts, detections and estimates, and a resumable
controller (module flag ``RESUMABLE``) continues from its last ``checkpoint``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import simpy

from twin.devices import Robot
from twin.missions.registry import controller_module
from twin.record.telemetry import Telemetry
from twin.scenario import Scenario, lake_polygon


@dataclass(frozen=True)
class TagInfo:
    """What the crew knows of a tag before the mission: its name and frequency."""

    name: str
    frequency_mhz: float


@dataclass
class TagOutcome:
    """What the mission concluded about one tag."""

    name: str
    frequency_mhz: float
    detected: bool = False
    estimate_xy_m: list[float] | None = None
    cov_m2: list[list[float]] | None = None
    localized: bool = False
    time_to_localize_s: float | None = None
    n_bearings: int = 0
    method: str | None = None
    reason: str = "never detected"
    estimate_t_s: float | None = None  # when the latest estimate was made


def uncertainty_m(cov: np.ndarray) -> float:
    """1-sigma length of the covariance's major axis, m (sqrt of the largest eigenvalue)."""
    c = np.asarray(cov, dtype=float)
    a, b, d = c[0, 0], c[0, 1], c[1, 1]
    return math.sqrt(max(0.5 * (a + d) + math.sqrt(0.25 * (a - d) ** 2 + b * b), 0.0))


class MissionContext:
    """Everything a controller may know besides its devices, and where it reports."""

    def __init__(self, env: simpy.Environment, scenario: Scenario, robots: list[Robot], telemetry: Telemetry,
                 resumed=None, truth: Callable[[], dict] | None = None,
                 on_dock: Callable[[str, bool], None] | None = None) -> None:
        self.env = env
        self.scenario = scenario
        self.robots = robots
        self.telemetry = telemetry
        self.water = lake_polygon(scenario)  # the map is known before the mission
        self.tags = [TagInfo(t.name, t.frequency_mhz) for t in scenario.tags]
        self.frequencies_mhz = tuple(t.frequency_mhz for t in self.tags)
        self.precision_m = scenario.mission.precision_m
        self.estimator = scenario.mission.estimator
        self.settings = scenario.mission.settings
        self.duration_s = scenario.mission.duration_s
        self.outcomes = {t.name: TagOutcome(t.name, t.frequency_mhz) for t in self.tags}
        self.localizations: list[dict] = []  # one ``localization`` record per beta-cautious run (summary)
        self.estimate_history: list[dict] = []  # every ``record_estimate`` call: tag, t_s, mean, cov, method
        self.sections: dict[str, Any] = {}  # a controller's own summary sections (``gather``)
        self.bearings: dict[str, int] = {r.name: 0 for r in robots}
        self.failed_bearings: dict[str, int] = {r.name: 0 for r in robots}
        self.returned_home: dict[str, bool | None] = {r.name: None for r in robots}
        self.claims: dict[str, str] = {}  # tag name -> the robot that took it on (multi-robot controllers)
        self.failures: dict[str, dict[str, int]] = {r.name: {} for r in robots}  # failed bearings: reason -> count
        self.events: list[str] = []
        self.report: dict[str, Any] = {}  # a controller's own state for its summary sections (``summary_sections``)
        self._sweep_id = 0
        self.resumed = resumed  # ResumePoint of the interrupted run, or None
        self.truth = truth  # the world's state for checkpoints (simulation, HIL), or None on hardware
        self.on_dock = on_dock  # on_dock(name, docked): the simulation switches its loads and status reports
        self.docked_s: dict[str, float | None] = {r.name: None for r in robots}  # when docked; None: out
        if resumed is not None:
            self._restore(resumed)

    def tag_by_frequency(self, frequency_mhz: float) -> TagInfo:
        return min(self.tags, key=lambda t: abs(t.frequency_mhz - frequency_mhz))

    # -- reporting -------------------------------------------------------------------
    def log(self, text: str, level: str = "info", robot: str | None = None) -> None:
        self.events.append(f"[{self.env.now:9.1f} s] {level}: {text}")
        self.telemetry.emit("log", self.env.now, level=level, text=text, robot=robot)

    def phase(self, robot: str, phase: str, detail: str = "") -> None:
        self.telemetry.emit("phase", self.env.now, robot=robot, phase=phase, detail=detail)
        self.log(f"{robot}: {phase}" + (f" ({detail})" if detail else ""), robot=robot)

    def dock(self, robot: str) -> None:
        """``robot`` is home and idle: docked (its hotel load off, unless the scenario's
        ``power.docked_w`` says what it draws there; it sends no status reports)."""
        self.docked_s[robot] = float(self.env.now)
        if self.on_dock is not None:
            self.on_dock(robot, True)

    def undock(self, robot: str) -> None:
        """``robot`` leaves its dock again (for work released later): hotel load back on."""
        self.docked_s[robot] = None
        if self.on_dock is not None:
            self.on_dock(robot, False)

    def next_sweep_id(self) -> int:
        self._sweep_id += 1
        return self._sweep_id

    def begin_sweep(self, robot: Robot, tag: TagInfo) -> tuple[int, Callable[[Any], None]]:
        """``(sweep_id, on_sample)`` for ``measure_bearing(..., on_sample=...)``: each sample
        is journaled as it is taken; pass ``sweep_id`` on to ``record_bearing``."""
        sweep = self.next_sweep_id()
        tel = self.telemetry

        def on_sample(s) -> None:
            if tel.enabled:
                tel.emit("sample", s.t_s, robot=robot.name, sweep_id=sweep, frequency_mhz=tag.frequency_mhz,
                         servo_rad=s.servo_rad, bearing_world_rad=s.angle_world_rad,
                         rssi_dbm=None if not math.isfinite(s.rssi_dbm) else s.rssi_dbm, n_pulses=s.n_pulses)

        return sweep, on_sample

    def record_bearing(self, robot: Robot, tag: TagInfo, result: Any, used_rad: float | None = None,
                       sweep_id: int | None = None, step: int | None = None, checkpoint: dict | None = None) -> None:
        """Count a bearing (``twin.bearing.BearingResult``) and emit it (and its samples,
        unless ``begin_sweep`` gave ``sweep_id`` and they went out as they came).
        ``checkpoint``: the controller's state after it; the record then is a checkpoint
        too (one record: a crash cannot fall between the bearing and its checkpoint)."""
        if result.ok:
            self.bearings[robot.name] += 1
        else:
            self.failed_bearings[robot.name] += 1
            self._count_failure(robot.name, result.reason)
        tel = self.telemetry
        if not tel.enabled:
            return
        if sweep_id is None:
            sweep, on_sample = self.begin_sweep(robot, tag)
            for s in result.samples:
                on_sample(s)
        else:
            sweep = sweep_id
        pose = result.sensor_pose
        tel.emit("bearing", self.env.now, robot=robot.name, sweep_id=sweep, tag=tag.name,
                 frequency_mhz=tag.frequency_mhz, ok=result.ok, reason=result.reason,
                 z_rad=result.z_rad if result.ok else None, z_twin_rad=result.z_twin_rad if result.ok else None,
                 used_rad=used_rad, sensor_xy_m=[pose.x_m, pose.y_m],
                 true_sensor_xy_m=getattr(result, "true_sensor_xy_m", None),
                 duration_s=result.duration_s, n_samples=len(result.samples), step=step,
                 **({} if checkpoint is None else {"checkpoint": self._checkpoint_fields(checkpoint)}))

    def _checkpoint_fields(self, state: dict) -> dict:
        return {"state": state, "truth": self.truth() if self.truth is not None else None}

    def _count_failure(self, robot: str, reason: str) -> None:
        """Failed bearings by reason; past 20 distinct reasons, by the text before the first colon."""
        why = self.failures[robot]
        if reason not in why and len(why) >= 20:
            reason = reason.split(":", 1)[0]
        why[reason] = why.get(reason, 0) + 1

    def checkpoint(self, robot: str, step: int, state: dict) -> None:
        """Journal a point the controller can resume from: its JSON ``state`` and (sim,
        HIL) the world's truth. Call it where every earlier measurement is recorded."""
        tel = self.telemetry
        if tel.enabled:
            tel.emit("checkpoint", self.env.now, robot=robot, step=step, **self._checkpoint_fields(state))

    def _restore(self, point) -> None:
        """Counts, failure reasons, detections, estimates and the log from the journal."""
        names = set(self.bearings)
        for rec in point.records:
            kind = rec["kind"]
            if kind == "bearing" and rec.get("robot") in names:
                if rec.get("ok"):
                    self.bearings[rec["robot"]] += 1
                else:
                    self.failed_bearings[rec["robot"]] += 1
                    self._count_failure(rec["robot"], rec.get("reason", ""))
            elif kind == "detection" and rec.get("tag") in self.outcomes:
                out = self.outcomes[rec["tag"]]
                if not out.detected:
                    out.detected, out.reason = True, "detected, no fix yet"
            elif kind == "estimate" and rec.get("tag") in self.outcomes:
                out = self.outcomes[rec["tag"]]
                out.detected = True
                out.estimate_xy_m, out.cov_m2 = list(rec["mean_xy_m"]), rec["cov_m2"]
                out.n_bearings, out.method = rec["n_bearings"], rec["method"]
                self._judge(out, rec["cov_m2"], rec.get("untrusted"), float(rec["t_s"]))
            elif kind == "log":
                self.events.append(f"[{rec['t_s']:9.1f} s] {rec.get('level', 'info')}: {rec.get('text', '')}")
            if kind in ("sample", "bearing") and isinstance(rec.get("sweep_id"), int):
                self._sweep_id = max(self._sweep_id, rec["sweep_id"])

    def _judge(self, out: TagOutcome, cov_m2, untrusted: str | None, t_s: float) -> None:
        """Set ``out.localized`` and ``out.reason`` for the estimate just stored: the flag
        always describes the stored estimate, so a later untrusted or wider estimate that
        replaces a localized one un-localizes the tag (``time_to_localize_s`` is when the
        stored estimate first met the target)."""
        u = uncertainty_m(np.asarray(cov_m2, dtype=float))
        was = out.localized
        if untrusted:
            out.localized, out.reason = False, f"not localized: {untrusted}"
        elif u <= self.precision_m:
            out.localized, out.reason = True, "localized"
        else:
            out.localized, out.reason = False, f"uncertainty {u:.1f} m above the {self.precision_m:g} m target"
        if out.localized and not was:
            out.time_to_localize_s = t_s
        elif not out.localized:
            out.time_to_localize_s = None

    def record_estimate(self, tag: TagInfo, mean_xy_m, cov_m2, n_bearings: int, method: str,
                        untrusted: str | None = None) -> TagOutcome:
        """Store the latest estimate of a tag; it is localized while this estimate's 1-sigma
        major axis (``uncertainty_m``) is at most the mission's ``precision_m`` and the
        controller trusts it (``untrusted``: why not, e.g. a fix inconsistent with its
        bearings); an estimate that fails either replaces a localized one and clears the flag."""
        out = self.outcomes[tag.name]
        out.detected = True
        out.estimate_xy_m = [float(mean_xy_m[0]), float(mean_xy_m[1])]
        cov = np.asarray(cov_m2, dtype=float)
        out.cov_m2 = cov.tolist()
        out.n_bearings = n_bearings
        out.method = method
        out.estimate_t_s = float(self.env.now)
        self._judge(out, cov, untrusted, float(self.env.now))
        self.estimate_history.append({"tag": tag.name, "t_s": out.estimate_t_s, "mean_xy_m": out.estimate_xy_m,
                                      "cov_m2": out.cov_m2, "method": method, "untrusted": untrusted})
        self.telemetry.emit("estimate", self.env.now, tag=tag.name, mean_xy_m=out.estimate_xy_m, cov_m2=out.cov_m2,
                            n_bearings=n_bearings, method=method, target_m=self.precision_m,
                            **({} if untrusted is None else {"untrusted": untrusted}))
        return out


def resume_refusal(scenario: Scenario) -> str | None:
    """Why the scenario's controller cannot resume a journal (None: it can): it is not
    ``RESUMABLE``, or its ``resume_refusal(scenario)`` says why not."""
    controller = controller_module(scenario.mission.controller)
    if not getattr(controller, "RESUMABLE", False):
        return f"controller {scenario.mission.controller!r} cannot resume from a journal"
    why = getattr(controller, "resume_refusal", None)
    return None if why is None else why(scenario)


def execute(env: simpy.Environment, robots: list[Robot], scenario: Scenario, telemetry: Telemetry | None = None,
            until_s: float | None = None, resumed=None, truth: Callable[[], dict] | None = None,
            on_dock: Callable[[str, bool], None] | None = None) -> MissionContext:
    """Run the mission controller until it ends, or the duration limit, or ``until_s``
    (``resumed``: continue the journaled mission; ``truth``: the world state for checkpoints;
    ``on_dock(name, docked)``: a robot docked, or left its dock)."""
    telemetry = telemetry or Telemetry()
    controller = controller_module(scenario.mission.controller)
    why = None if resumed is None else resume_refusal(scenario)
    if why:
        raise ValueError(why)
    ctx = MissionContext(env, scenario, robots, telemetry, resumed, truth, on_dock)
    mission = env.process(controller.run(env, robots, ctx))
    limit = scenario.mission.duration_s if until_s is None else min(until_s, scenario.mission.duration_s)
    deadline = env.timeout(max(limit - env.now, 0.0))
    env.run(until=mission | deadline)
    if not mission.triggered:
        ctx.log(f"duration limit reached at {env.now:.0f} s", level="warn")
    return ctx
