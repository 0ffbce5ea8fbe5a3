"""Signing against ArduPilot's real Rover SITL: a signed driver facing an autopilot without
a key says so; ``twin rig provision-signing`` puts the rig's key on it (disarmed); then
the signed driver comes up."""

from __future__ import annotations

import pytest

from hardware.bridge import Bridge, realtime_env
from hardware.mavlink_vehicle import MavlinkVehicle
from hardware.rig import VehicleRig, load_rig
from hardware.sitl import Sitl, sitl_binary, sitl_dir
from twin.cli import build_parser

SPEEDUP = 10.0
ORIGIN = (44.9934, -93.0572)

pytestmark = pytest.mark.skipif(sitl_binary() is None,
                                reason=f"ArduPilot SITL not found at {sitl_dir() / 'ardurover'} (set TWIN_SITL_DIR)")


def _bring_up(cfg: VehicleRig, key: bytes):
    env = realtime_env(1.0 / SPEEDUP)
    bridge = Bridge(env)
    v = MavlinkVehicle(bridge, cfg, ORIGIN, signing_key=key, name="boat")
    try:
        return env.run(until=v.wait_ready()), v.not_ready_reason, v.autopilot_summary()["signing"]
    finally:
        bridge.close()


def test_sitl_provision_signing_then_a_signed_bring_up(tmp_path, capsys):
    sitl = Sitl(*ORIGIN, speedup=SPEEDUP)
    try:
        rig = tmp_path / "rig.yaml"
        rig.write_text(f"robots:\n  - name: boat1\n    vehicle:\n      connection: '{sitl.connection}'\n"
                       f"      signing_key_file: boat.key\n    servo: {{port: /dev/null}}\n")
        cfg = load_rig(rig).robots[0].vehicle
        (tmp_path / "boat.key").write_text(bytes(range(1, 33)).hex())
        key = cfg.signing_key(tmp_path)
        ok, why, _ = _bring_up(VehicleRig(connection=sitl.connection, ready_timeout_s=300.0), None)  # unsigned: up
        assert ok, why
        signed = VehicleRig(connection=sitl.connection, ready_timeout_s=20.0)
        ok, why, _ = _bring_up(signed, key)
        assert not ok and "the autopilot has no signing key" in why and "provision-signing" in why
        args = build_parser().parse_args(["rig", "provision-signing", str(rig), "--timeout", "20"])
        assert args.func(args) == 0
        assert "signing key set and a signed HEARTBEAT checked" in capsys.readouterr().out
        ok, why, sig = _bring_up(signed, key)
        assert ok, why
        assert sig["unsigned"] == 0 and sig["forged"] == 0
    finally:
        assert sitl.stop() is not None
