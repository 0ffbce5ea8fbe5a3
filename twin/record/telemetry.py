"""The telemetry stream: every observable thing that happens in a run, as one record.

A record is a flat JSON-able dict ``{"kind": str, "t_s": float, ...}``. The world and the
controllers emit records; sinks (the journal, the Rerun recorder, a list in tests)
consume them. With no sink attached, ``Telemetry.enabled`` is False and emitters skip the
work of building records, so a run without recording pays nothing.

Record kinds and their fields (all positions local ENU metres, angles rad CCW from east):

``run_start``  scenario, seed, scenario_digest (of its content after --set and --seed,
               ``twin.record.attach.scenario_digest``), origin_lat_lon ([lat, lon] or None), lake_outline_xy_m
               ([[x, y], ...]), islands_xy_m ([[[x, y], ...], ...]), tags ([{name,
               frequency_mhz, true_xy_m (None on hardware)}]), robots ([{name, kind,
               home_xy_m}]), precision_m (target), duration_s
``pose``       robot, true_xy_m (None on hardware), est_xy_m, heading_rad, fix (bool)
               (in simulation every 10 s of simulated time, ``twin.world.RECORD_PERIOD_S``,
               with a ``battery`` record)
``tag``        tag, true_xy_m: a moving tag's true position at one of its motion steps
               (t_s = the step's time; simulation only, not for fixed tags)
``battery``    robot, soc, voltage_v, power_w, energy_used_wh
``sample``     robot, sweep_id, frequency_mhz, servo_rad, bearing_world_rad, rssi_dbm
               (None when nothing heard), n_pulses
``bearing``    robot, sweep_id, tag, frequency_mhz, ok, reason, z_rad, z_twin_rad,
               used_rad (the half an estimator used, or None), sensor_xy_m (estimated),
               true_sensor_xy_m (None on hardware), duration_s, n_samples, step (the
               controller's plan step, e.g. the scripted waypoint index, or None),
               checkpoint ({state, truth} as in ``checkpoint``: the bearing is one; optional)
``estimate``   tag, mean_xy_m, cov_m2 ([[a, b], [b, c]]), n_bearings, method, target_m,
               untrusted (why the controller does not trust the fix; only when it does not)
``detection``  robot, tag, frequency_mhz, rssi_dbm, xy_m
``message``    src, dst, delivered (bool), reason, latency_s, distance_m, topic
``link``       a, b, up (bool), distance_m
``phase``      robot, phase, detail
``lane``       robot, lane (index in the whole lake's coverage lanes), of (their number),
               status ("done": driven to its end; the multi-robot executive)
``plan``       robot, next_xy_m, why
``path``       robot, name ("route", "lanes", "local_search", ...), points_xy_m
``circle``     robot, tag, center_xy_m, radius_m, name
``gather_plan`` robot, regions_xy_m (rings of the regions clipped to the lake), covering_xy_m
               (Algorithm 9.1's points x), covered_radius_m (2R), locations_xy_m (as moved
               into water), planned_xy_m (as Algorithm 9.1 put them), tour_xy_m (home,
               locations in order, home), and the plan's numbers (``GatherPlan.summary``)
``log``        level ("info" | "warn" | "error"), text, robot (or None)
``checkpoint`` robot, step, state (the controller's JSON state to resume from), truth
               (the world's state to restore, ``twin.sim.snapshot``; None on hardware)
``resume``     attempt (2 for the first resume), from_t_s (the checkpoint's time, or None
               to restart from the beginning), step, bearings (completed ones in the
               journal), last_t_s (the journal's last record); replaces ``run_start`` in a
               resumed run appending to the same journal. Simulation restores the world
               at the checkpoint and its times restart at from_t_s; on hardware and
               under HIL (whose emulated world is restored too) times go on from last_t_s
``run_end``    summary (the run summary dict)

On hardware every record also carries ``wall_time`` (Unix seconds), from the clock given
as ``Telemetry(wall_clock=time.time)``; simulated runs have none, so they stay
deterministic.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol

KINDS = frozenset(
    "run_start pose tag battery sample bearing estimate detection message link phase lane plan path circle gather_plan log "
    "checkpoint "
    "resume run_end".split()
)


class Sink(Protocol):
    def write(self, record: dict[str, Any]) -> None: ...

    def close(self) -> None: ...


class Telemetry:
    """Fans records out to sinks. Cheap when no sink is attached (check ``enabled``)."""

    def __init__(self, sinks: list[Sink] | None = None, wall_clock: Callable[[], float] | None = None) -> None:
        self.sinks: list[Sink] = list(sinks or [])
        self.wall_clock = wall_clock

    @property
    def enabled(self) -> bool:
        return bool(self.sinks)

    def add(self, sink: Sink) -> None:
        self.sinks.append(sink)

    def emit(self, kind: str, t_s: float, **fields: Any) -> None:
        if not self.sinks:
            return
        if kind not in KINDS:
            raise ValueError(f"unknown telemetry kind {kind!r}")
        record = {"kind": kind, "t_s": float(t_s), **fields}
        if self.wall_clock is not None:
            record["wall_time"] = self.wall_clock()
        for sink in self.sinks:
            sink.write(record)

    def write(self, record: dict[str, Any]) -> None:
        """A record built by its emitter (``kind`` one of ``KINDS``, ``t_s`` a float, the
        kind's fields; the world's recorder) to every sink, as ``emit`` would."""
        if self.wall_clock is not None:
            record["wall_time"] = self.wall_clock()
        for sink in self.sinks:
            sink.write(record)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()


class ListSink:
    """Keeps records in memory (tests, and the recorder's buffer)."""

    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []

    def write(self, record: dict[str, Any]) -> None:
        self.records.append(record)

    def close(self) -> None:
        pass

    def of(self, kind: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r["kind"] == kind]


class CallbackSink:
    def __init__(self, fn: Callable[[dict[str, Any]], None]) -> None:
        self.fn = fn

    def write(self, record: dict[str, Any]) -> None:
        self.fn(record)

    def close(self) -> None:
        pass
