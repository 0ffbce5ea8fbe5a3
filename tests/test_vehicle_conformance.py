"""What the ``Vehicle`` interface promises, checked against the twin's MAVLink vehicle
emulator and against ArduPilot's real Rover SITL (``../shared/sitl/ardurover``, motorboat
model), so the two cannot drift apart (the Gymnasium ``check_env`` idea).

One vehicle per backend for the whole module, in mission order: just booted (arming
refused, with the autopilot's reason), ready (a real position, failsafe parameters set),
a scripted mission (each waypoint within the arrival radius, at the scenario's speed,
not ArduPilot's WP_SPEED of 5 m/s; HOLD and disarmed at the end), and link loss (our
heartbeats stop: the autopilot's own GCS failsafe puts the boat in HOLD). SITL runs at
``SPEEDUP`` times real time and is stopped by its PID; without the binary the SITL cases
skip, saying where it was looked for.
"""

from __future__ import annotations

import math
import statistics

import pytest

from hardware.bridge import Bridge, realtime_env
from hardware.errors import VehicleRefused
from hardware.mavlink_link import ROVER_MODES, mavlink
from hardware.mavlink_vehicle import MavlinkVehicle
from hardware.rig import VehicleRig
from hardware.sitl import Sitl, sitl_binary, sitl_dir

SPEEDUP = 10.0  # SITL keeps up with 30 on an idle 2-core machine; 10 leaves room for a busy one
SPEED_MPS = 1.0  # the scenario's speed (ArduPilot's defaults say WP_SPEED 5)
SQUARE = [(15.0, 0.0), (15.0, 15.0), (0.0, 0.0)]  # metres from the start


class EmulatorBackend:
    name = "emulator"

    def __init__(self) -> None:
        from twin.emulators.hil import free_udp_address
        from twin.emulators.mavlink_vehicle import MavlinkVehicleEmulator
        from twin.emulators.world import EmuWorld
        from twin.scenario import load_scenario

        self.factor = 1.0 / SPEEDUP
        scenario = load_scenario("scenarios/default.yaml")
        self.world = EmuWorld(scenario, self.factor)
        self.robot = self.world.robots[scenario.robots[0].name]
        o = scenario.lake.origin
        self.origin = (o.lat_deg, o.lon_deg)
        self.bind = free_udp_address()
        self.emu = MavlinkVehicleEmulator(self.world, self.robot, self.origin, peer=self.bind, boot_s=20.0,
                                          params={"WP_SPEED": 5.0})  # SITL's defaults
        self.connection = f"udpout:{self.emu.endpoint}"
        self.start_xy = tuple(float(c) for c in self.robot.true_xy(0.0))
        self.world.clock.start()

    def close(self) -> None:
        self.emu.close()


class SitlBackend:
    name = "sitl"

    def __init__(self) -> None:
        self.factor = 1.0 / SPEEDUP
        self.origin = (44.9934, -93.0572)
        self.sitl = Sitl(*self.origin, speedup=SPEEDUP)
        self.connection, self.bind = self.sitl.connection, None
        self.start_xy = (0.0, 0.0)

    def close(self) -> None:
        assert self.sitl.stop() is not None  # ended by its PID


@pytest.fixture(scope="module", params=["emulator", "sitl"])
def backend(request):
    if request.param == "sitl" and sitl_binary() is None:
        pytest.skip(f"ArduPilot SITL not found at {sitl_dir() / 'ardurover'} (set TWIN_SITL_DIR)")
    b = EmulatorBackend() if request.param == "emulator" else SitlBackend()
    yield b
    b.close()


class Driver:
    """A ``MavlinkVehicle`` on the backend, its log and every HEARTBEAT it saw."""

    def __init__(self, b) -> None:
        self.env = realtime_env(b.factor)
        self.bridge = Bridge(self.env)
        self.log: list[tuple[str, str]] = []
        self.v = MavlinkVehicle(self.bridge, VehicleRig(connection=b.connection, bind_address=b.bind,
                                                          ready_timeout_s=300.0), b.origin,
                                speed_mps=SPEED_MPS, report=lambda level, text: self.log.append((level, text)),
                                name="boat")
        self.heartbeats: list = []
        self.speeds: list[tuple[float, float, float, float]] = []  # (t, x, y, ground speed)
        self.v.listeners.append(self._listen)

    def _listen(self, msg) -> None:
        if msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            self.heartbeats.append(msg)
        elif msg.get_type() == "GLOBAL_POSITION_INT" and msg.lat:
            p = self.v.pose()
            self.speeds.append((self.env.now, p.x_m, p.y_m, math.hypot(msg.vx, msg.vy) / 100))

    def run(self, gen):
        out = self.env.run(until=self.env.process(gen))
        return out

    def close(self) -> None:
        self.bridge.close()


@pytest.fixture
def driver(backend):
    d = Driver(backend)
    yield d
    d.close()


def _ready(d):
    ok = yield d.v.wait_ready()
    assert ok, d.v.not_ready_reason


def test_just_booted_arming_is_refused_with_the_autopilots_reason(backend, driver):
    """First in the module: the autopilot has only just started."""
    v = driver.v

    def proc():
        yield v.env.process(v._wait_until(lambda: v.link_up, 30.0, lambda: None, 0.1))
        res = yield v.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        yield driver.env.timeout(2.0)
        return res

    res = driver.run(proc())
    assert v.link_up
    assert res not in (None, mavlink.MAV_RESULT_ACCEPTED)
    texts = [t for _, sev, t in v.statustexts if sev <= mavlink.MAV_SEVERITY_WARNING]
    assert any(t.startswith(("Arm", "PreArm")) for t in texts), texts
    assert not v.armed and v.missing()  # no real position yet

    def goto():  # the driver: the goto fails with the refusal, reason included
        try:
            yield v.goto(backend.start_xy[0] + 5, backend.start_xy[1])
        except VehicleRefused as exc:
            return str(exc)
        return None

    why = driver.run(goto())
    assert why and "refused by the autopilot" in why and ":" in why.split("refused by the autopilot")[1], why
    assert v.refusals and any(level == "error" for level, _ in driver.log)


def test_bring_up_waits_for_a_real_position_and_sets_the_failsafe(backend, driver):
    v = driver.v
    driver.run(_ready(driver))
    p = v.pose()
    assert p.fix and math.dist((p.x_m, p.y_m), backend.start_xy) < 10.0  # not (0, 0): 6,369 km away
    assert v.gps_fix_type >= 3 and v.home is not None and v.ekf_flags & mavlink.EKF_POS_HORIZ_ABS
    assert v.param_report["MAV_GCS_SYSID"]["value"] == 255 == v.cfg.gcs_system_id
    assert v.param_report["FS_GCS_ENABLE"] == {"value": 1.0, "wanted": 1.0, "set_from": 0.0}  # off by default
    assert v.param_report["FS_ACTION"]["value"] == 2.0  # Hold
    hb = driver.heartbeats[-1]
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == mavlink.MAV_TYPE_SURFACE_BOAT
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & 0x80
    # Rover: STANDBY in HOLD, ACTIVE in any other mode, armed or not
    assert hb.system_status == (mavlink.MAV_STATE_STANDBY if hb.custom_mode == ROVER_MODES["HOLD"]
                                else mavlink.MAV_STATE_ACTIVE)


def test_scripted_mission_reaches_each_waypoint_at_the_scenarios_speed_and_ends_held(backend, driver):
    v = driver.v
    x0, y0 = backend.start_xy
    legs = []

    def proc():
        yield from _ready(driver)
        for dx, dy in SQUARE:
            t0 = driver.env.now
            res = yield v.goto(x0 + dx, y0 + dy)
            p = v.pose()
            legs.append((res, math.dist((p.x_m, p.y_m), (x0 + dx, y0 + dy)), t0, driver.env.now,
                         driver.heartbeats[-1]))
        end = yield v.finish()
        return end

    end = driver.run(proc())
    wps = [(x0 + dx, y0 + dy) for dx, dy in SQUARE]
    for (res, off, t0, t1, hb), wp, prev in zip(legs, wps, [(x0, y0)] + wps):
        assert res.reached, res
        assert off <= v.cfg.arrive_radius_m
        assert hb.custom_mode == ROVER_MODES["GUIDED"] and hb.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == mavlink.MAV_STATE_ACTIVE
        cruising = [s for t, x, y, s in driver.speeds
                    if t0 <= t <= t1 and math.dist((x, y), wp) > 4 and math.dist((x, y), prev) > 4]
        assert len(cruising) >= 3
        assert statistics.median(cruising) == pytest.approx(SPEED_MPS, abs=0.25)  # not WP_SPEED 5
    assert end == {"mode": "HOLD", "armed": False, "link_up": True}
    hb = driver.heartbeats[-1]
    assert hb.custom_mode == ROVER_MODES["HOLD"] and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert v.autopilot_summary()["end"] == end


def test_link_loss_the_autopilots_own_failsafe_holds_the_boat(backend, driver):
    v = driver.v
    x0, y0 = backend.start_xy
    out = {}

    def proc():
        yield from _ready(driver)
        going = v.goto(x0 + 60.0, y0)
        yield driver.env.timeout(8.0)
        assert not going.triggered and v.mode == ROVER_MODES["GUIDED"]
        v.link.heartbeats_paused = True  # the GCS goes quiet; the vehicle's heartbeats still come
        out["paused_at"] = driver.env.now
        out["res"] = yield going
        out["held_at"] = driver.env.now
        yield driver.env.timeout(3.0)
        out["status"] = driver.heartbeats[-1].system_status
        v.link.heartbeats_paused = False
        out["end"] = yield v.finish()

    driver.run(proc())
    res = out["res"]
    assert not res.reached and "the autopilot switched to HOLD" in res.reason, res
    assert v.link_up  # the vehicle never went silent: this was ArduPilot's failsafe, not ours
    # FS_GCS_TIMEOUT is 5 s (on the autopilot's clock; ours runs no slower than it)
    assert out["held_at"] - out["paused_at"] >= 4.0
    texts = [t for _, _, t in v.statustexts]
    assert any("ailsafe" in t for t in texts), texts
    assert out["end"]["mode"] == "HOLD" and out["end"]["armed"] is False
