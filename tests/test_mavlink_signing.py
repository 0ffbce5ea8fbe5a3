"""MAVLink 2 signing and the network edge of the vehicle link: forged and replayed packets,
sockets on loopback, the emulator's one peer, key files, and key provisioning (against
the emulator here; against ArduPilot SITL in ``test_sitl_signing``)."""

from __future__ import annotations

import socket
import time

import pytest

from hardware.bridge import Bridge, realtime_env
from hardware.mavlink_link import mavlink, verified_check_signature
from hardware.mavlink_vehicle import MavlinkVehicle
from hardware.rig import VehicleRig
from hardware.signing import ProvisionError, ensure_key_file, provision
from twin.emulators.hil import free_udp_address
from twin.emulators.mavlink_vehicle import MavlinkVehicleEmulator
from twin.emulators.world import EmuWorld
from twin.scenario import load_scenario

KEY = bytes(range(32))
FACTOR = 0.1


def _sender(key: bytes, timestamp: int, system: int = 1):
    m = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    m.signing.secret_key, m.signing.sign_outgoing, m.signing.timestamp, m.signing.link_id = key, True, timestamp, 0
    return m


def _heartbeat(m) -> bytes:
    return m.heartbeat_encode(mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3).pack(m)


def _receiver():
    rx = mavlink.MAVLink(None)
    rx.signing.secret_key, rx.signing.timestamp = KEY, 0
    verified_check_signature(rx)
    return rx


def _parse(rx, buf: bytes):
    try:
        return rx.parse_buffer(buf) or []
    except mavlink.MAVError:
        return None


def test_a_forged_future_timestamp_does_not_lock_the_genuine_sender_out():
    rx = _receiver()
    forged = _heartbeat(_sender(b"\x55" * 32, 10 ** 13))  # the peer's ids, a wrong key, a far future time
    assert _parse(rx, forged) is None and rx.forged_count == 1
    assert rx.signing.stream_timestamps == {}  # nothing about the stream changed
    genuine = _sender(KEY, 1000)
    assert [m.get_type() for m in _parse(rx, _heartbeat(genuine))] == ["HEARTBEAT"]
    replay = _heartbeat(_sender(KEY, 1000))  # a recorded genuine packet, sent again
    assert _parse(rx, replay) is None and rx.forged_count == 1  # refused as old, not counted as forged
    assert _parse(rx, _heartbeat(genuine)) and rx.signing.goodsig_count == 2


@pytest.fixture(scope="module")
def world():
    w = EmuWorld(load_scenario("scenarios/default.yaml"), FACTOR)
    w.clock.start()
    return w


def _emulator(world, key=None, boot_s=0.0):
    peer = free_udp_address()
    o = world.scenario.lake.origin
    emu = MavlinkVehicleEmulator(world, next(iter(world.robots.values())), (o.lat_deg, o.lon_deg), peer=peer,
                                 signing_key=key, boot_s=boot_s)
    return emu, VehicleRig(connection=f"udpout:{emu.endpoint}", bind_address=peer, signing_key_hex=
                           key.hex() if key else None), (o.lat_deg, o.lon_deg)


def _driver(cfg, origin, key=None):
    env = realtime_env(FACTOR)
    bridge = Bridge(env)
    log = []
    v = MavlinkVehicle(bridge, cfg, origin, signing_key=key, report=lambda lv, tx: log.append((lv, tx)), name="boat")
    return env, bridge, v, log


def test_forged_packets_to_the_driver_are_ignored_and_counted(world):
    emu, cfg, origin = _emulator(world, KEY)
    env, bridge, v, log = _driver(cfg, origin, KEY)
    try:
        assert v.conn.port.getsockname()[0] == "127.0.0.1"  # never 0.0.0.0
        assert env.run(until=v.wait_ready()), v.not_ready_reason
        port = v.conn.port.getsockname()[1]
        forger = _sender(b"\x66" * 32, 10 ** 13)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(50):
                s.sendto(_heartbeat(forger), ("127.0.0.1", port))
        seen = v.heartbeats_seen
        env.run(until=env.now + 5.0)
        assert v.heartbeats_seen >= seen + 2 and v.link_up  # the genuine stream goes on
        sig = v.autopilot_summary()["signing"]
        assert sig["signed"] and sig["forged"] == 50
        assert any(lv == "warn" and "wrong signature ignored" in tx for lv, tx in log)
    finally:
        bridge.close()
        emu.close()


def test_the_emulator_serves_only_its_peer_and_survives_3000_senders(world):
    emu, cfg, origin = _emulator(world)
    env, bridge, v, _ = _driver(cfg, origin)
    try:
        assert env.run(until=v.wait_ready()), v.not_ready_reason
        probe = _heartbeat(mavlink.MAVLink(None, srcSystem=255, srcComponent=190))
        keep = []
        for i in range(3000):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.sendto(probe, ("127.0.0.1", emu.port))
            (keep.append(s) if i % 300 == 0 else s.close())
        seen = v.heartbeats_seen
        env.run(until=env.now + 5.0)
        assert v.link_up and v.heartbeats_seen >= seen + 2  # telemetry still flows to the peer
        assert emu.foreign > 1000  # (loopback may drop some of a burst of 3,000)
        assert emu._thread.is_alive()
        for s in keep:  # nobody else was answered
            s.setblocking(False)
            with pytest.raises(BlockingIOError):
                s.recv(1000)
            s.close()
    finally:
        bridge.close()
        emu.close()


@pytest.mark.parametrize("text, why", [("", "64 hex digits"), ("ab", "not 1 bytes"), ("zz" * 32, "64 hex digits")])
def test_a_short_or_empty_key_file_is_an_error(tmp_path, text, why):
    (tmp_path / "k.key").write_text(text)
    cfg = VehicleRig(connection="udpout:127.0.0.1:1", signing_key_file="k.key")
    with pytest.raises(ValueError, match=why):
        cfg.signing_key(tmp_path)


def test_a_missing_key_file_is_created_with_a_random_key(tmp_path):
    cfg = VehicleRig(connection="udpout:127.0.0.1:1", signing_key_file="new.key")
    key = ensure_key_file(cfg, tmp_path)
    assert len(key) == 32 and cfg.signing_key(tmp_path) == key
    assert (tmp_path / "new.key").stat().st_mode & 0o777 == 0o600


def test_udpout_to_another_machine_needs_a_bind_address():
    from hardware.rig import load_rig_text

    text = "robots:\n  - name: b\n    vehicle: {connection: 'udpout:192.168.2.2:14550'}\n    servo: {port: p}\n"
    with pytest.raises(ValueError, match=r"rig.yaml:3: robots\[0\].vehicle.bind_address: .*not on this machine"):
        load_rig_text(text, "rig.yaml")


def test_provisioning_puts_the_key_on_a_disarmed_vehicle_only(world):
    emu, cfg, origin = _emulator(world)
    try:
        assert "signed HEARTBEAT checked" in provision(cfg, KEY, timeout_s=10.0)
        assert emu.conn.mav.signing.secret_key == KEY
    finally:
        emu.close()
    emu, cfg, origin = _emulator(world)
    try:
        emu.armed = True
        with pytest.raises(ProvisionError, match="armed: disarm it first"):
            provision(cfg, KEY, timeout_s=10.0)
        assert emu.conn.mav.signing.secret_key is None
    finally:
        emu.close()


def test_a_signed_driver_says_the_autopilot_has_no_key(world):
    emu, cfg, origin = _emulator(world)  # no key on the vehicle
    env, bridge, v, _ = _driver(cfg, origin, KEY)
    try:
        t = time.monotonic()
        assert env.run(until=v.wait_ready(30.0)) is False
        assert time.monotonic() - t < 30
        assert "unsigned messages refused: the autopilot has no signing key" in v.not_ready_reason
        assert "provision-signing" in v.not_ready_reason
    finally:
        bridge.close()
        emu.close()
