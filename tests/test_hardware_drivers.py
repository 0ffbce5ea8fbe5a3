"""Hardware drivers against the twin's emulators, one device at a time (no world run)."""

from __future__ import annotations

import math
import random
import threading
import time

import pytest

from hardware.bridge import Bridge, realtime_env
from hardware.errors import DeviceTimeout, ServoStall
from hardware.rig import RigError, ServoRig, load_rig, load_rig_text
from hardware.rssi_receiver import parse_line
from twin.emulators.dynamixel import DynamixelEmulator, crc16, packet, stuff, unstuff
from twin.emulators.nmea import gga_rmc

FACTOR = 0.05


def test_rigs_ship_and_load():
    assert load_rig("hardware/rigs/emulators.yaml").robots[0].name == "*"
    q = load_rig("hardware/rigs/qboat.yaml")
    assert q.robots[0].servo.min_deg == -180 and q.robots[0].vehicle.hold_mode == "HOLD"


@pytest.mark.parametrize("text, where", [
    ("robots:\n  - name: b\n    vehicle: {connection: x}\n    servo: {port: p, id: 300}\n", "rig.yaml:4: robots[0].servo.id:"),
    ("robots:\n  - name: b\n    vehicle: {connection: x, signing_key_hex: abcd}\n    servo: {port: p}\n",
     "rig.yaml:3: robots[0].vehicle.signing_key_hex: must be 32 bytes"),
    ("robots:\n  - name: b\n    vehicle: {connection: x}\n    servo: {port: p}\n    gps: {sorce: gpsd}\n",
     "rig.yaml:5: robots[0].gps.sorce: unknown field"),
])
def test_rig_errors_are_one_line_with_file_and_line(text, where):
    with pytest.raises(RigError) as err:
        load_rig_text(text, "rig.yaml")
    assert str(err.value).startswith(where) and "\n" not in str(err.value)


def test_bridge_times_out_a_dead_device_and_never_hangs():
    env = realtime_env(0.01)
    bridge = Bridge(env)
    worker = bridge.worker("dead")
    release = threading.Event()
    ev = bridge.call(worker, release.wait, 30, timeout_s=2.0, what="dead device")
    ok = bridge.call(bridge.worker("alive"), lambda: 42, timeout_s=2.0, what="alive")
    out = {}

    def proc():
        out["alive"] = yield ok
        try:
            yield ev
        except DeviceTimeout as exc:
            out["timeout"] = (env.now, str(exc))

    # a deadline test: the loop must come back while the dead call is still blocked. The
    # 20 s of wall time only separates "returned" from "hung" (the timeout is 1 s of wall)
    loop = threading.Thread(target=env.run, kwargs={"until": env.process(proc())}, daemon=True)
    loop.start()
    loop.join(20.0)
    returned = not loop.is_alive()
    release.set()
    loop.join()
    bridge.close()
    assert returned, "the SimPy loop waited for a dead device"
    assert out["alive"] == 42
    t, text = out["timeout"]
    assert 2.0 <= t and "dead device" in text  # 2 s env, or the 1 s wall floor (100 env s), or later



def test_a_stall_before_the_mission_is_not_raced_through_after_resync():
    """A blocked loop (bring-up, imports) then ``resync``: the next env second takes its
    wall time (a lower bound, which a busy machine only lengthens), and device stamps map
    to env time from there on. Without it the env runs its backlog at once: a goto's
    deadline then expires before the boat has moved (seen in CI under load)."""
    factor = 0.01
    env = realtime_env(factor)
    bridge = Bridge(env)
    env.run(until=1.0)
    time.sleep(0.3)  # blocked for 30 env s
    env.run(until=2.0)  # (behind by 29 env s: run at once)
    time.sleep(0.3)
    bridge.resync()
    assert env.now == 2.0 and abs(bridge.env_time_of_unix(time.time()) - 2.0) < 0.1 / factor
    waited = time.monotonic()
    env.run(until=12.0)
    assert time.monotonic() - waited >= 10.0 * factor * 0.95  # 10 env s took their 0.1 s of wall
    assert bridge.wall_now_env() >= 12.0 - 1e-6
    bridge.close()

def test_dynamixel_crc_and_stuffing_match_the_sdk():
    from dynamixel_sdk import PacketHandler

    pk = PacketHandler(2.0)
    rnd = random.Random(1)
    for _ in range(200):
        data = bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 40)))
        assert crc16(data) == pk.updateCRC(0, list(data), len(data))
        assert unstuff(stuff(data)) == data
    # the e-Manual's example: PING to id 1 is FF FF FD 00 01 03 00 01 19 4E
    assert packet(1, 0x01, b"") == bytes.fromhex("FFFFFD000103000119 4E".replace(" ", ""))


def _servo(emu, **kw):
    env = realtime_env(FACTOR)
    bridge = Bridge(env)
    from hardware.dynamixel_servo import DynamixelServo

    reports = []
    servo = DynamixelServo(bridge, ServoRig(port=emu.device, baud=1000000, packet_timeout_ms=200, **kw),
                           report=lambda level, text: reports.append((level, text)))
    return env, bridge, servo, reports


def test_servo_moves_reports_position_and_detects_a_stall():
    t0 = time.monotonic()
    emu = DynamixelEmulator(lambda: (time.monotonic() - t0) / FACTOR)
    # the emulator's overload comes 1 s after the jam; the driver's own no-progress rule
    # (stall_s, 1 s by default) would race it on a busy machine: here it waits 10 s
    env, bridge, servo, reports = _servo(emu, stall_s=10.0)
    out = {}

    def proc():
        out["model"] = yield servo.setup()
        t = env.now
        out["a"] = yield servo.rotate_to(math.radians(90))
        out["move_s"] = env.now - t
        out["beyond"] = yield servo.rotate_to(math.radians(400))  # clamped to the cable-wrap limit
        emu.block(math.radians(100))
        try:
            yield servo.rotate_to(0.0)
        except ServoStall as exc:
            out["stall"] = exc
        emu.block(None)
        out["after"] = yield servo.rotate_to(math.radians(-30))  # rebooted and moving again

    env.run(until=env.process(proc()))
    bridge.close()
    emu.close()
    assert out["model"] == 1020  # XM430-W350
    assert out["a"] == pytest.approx(math.radians(90), abs=math.radians(1))
    # 90 deg at 60 deg/s, 0.5 s settle: never faster; the arrival is seen by position, not
    # by giving up at the move timeout (how much slower is wall-clock scheduling, not asserted)
    assert 1.5 + 0.5 - 0.2 < out["move_s"] < servo.cfg.move_timeout_s
    assert out["beyond"] == pytest.approx(math.radians(165), abs=math.radians(1))
    assert "overload" in str(out["stall"]) and out["stall"].angle_rad == pytest.approx(math.radians(100), abs=0.05)
    assert servo.stalls == 1 and reports and reports[0][0] == "error"
    assert out["after"] == pytest.approx(math.radians(-30), abs=math.radians(1))


def test_servo_without_an_overload_stalls_by_current_and_no_progress():
    """A jam the servo never flags: the driver's own rule (no progress for stall_s at a
    stall current) ends the move where it stopped."""
    t0 = time.monotonic()
    emu = DynamixelEmulator(lambda: (time.monotonic() - t0) / FACTOR, overload_s=1e9)
    env, bridge, servo, reports = _servo(emu)
    out = {}

    def proc():
        yield servo.setup()
        emu.block(math.radians(40))
        try:
            yield servo.rotate_to(math.radians(90))
        except ServoStall as exc:
            out["stall"] = exc

    env.run(until=env.process(proc()))
    bridge.close()
    emu.close()
    assert "from the goal" in str(out["stall"]) and "overload" not in str(out["stall"])
    assert out["stall"].angle_rad == pytest.approx(math.radians(40), abs=0.05)
    assert servo.stalls == 1 and reports[-1][0] == "error"


def test_servo_timeout_when_the_bus_is_dead():
    t0 = time.monotonic()
    emu = DynamixelEmulator(lambda: (time.monotonic() - t0) / FACTOR)
    env, bridge, servo, _ = _servo(emu)
    out = {}

    def proc():
        yield servo.setup()
        emu.muted = True
        try:
            yield servo.rotate_to(1.0)
        except DeviceTimeout as exc:
            out["timeout"] = str(exc)

    env.run(until=env.process(proc()))
    bridge.close()
    emu.close()
    assert "no status packet" in out["timeout"] or "no answer" in out["timeout"]


def test_rssi_and_nmea_lines():
    assert parse_line("P,1700000000.5,48.5,-101.2") == ("P", 1700000000.5, 48.5, -101.2)
    assert parse_line("1700000000.5,48.5,-101.2")[0] == "P"
    k, t, f, v = parse_line("N,1700000000.0,-125")
    assert k == "N" and math.isnan(f) and v == -125
    assert parse_line("# comment") is None and parse_line("P,x,y,z") is None
    import pynmea2

    lines = gga_rmc(1700000000.0, 44.99, -93.05, True).decode().split()
    gga = pynmea2.parse(lines[0], check=True)
    assert gga.gps_qual == 1 and gga.latitude == pytest.approx(44.99, abs=1e-6)
    assert gga.longitude == pytest.approx(-93.05, abs=1e-6)
    assert pynmea2.parse(gga_rmc(1700000000.0, 0, 0, False).decode().split()[1], check=True).status == "V"
