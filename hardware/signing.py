"""Put a rig's MAVLink 2 signing key on its autopilot (``twin rig provision-signing RIG.yaml``).

ArduPilot takes a key from a SETUP_SIGNING message (key and initial timestamp), stores
it and signs from then on; it ignores SETUP_SIGNING while armed and sends no ack. So:
connect unsigned, wait for the vehicle's HEARTBEAT, refuse if it is armed, send
SETUP_SIGNING a few times, then switch our side to the key and wait for a HEARTBEAT
whose signature checks: only that counts as done. A rig whose ``signing_key_file`` does
not exist yet gets a fresh random key written there (hex, mode 0600) first.
"""

from __future__ import annotations

import os
import secrets
import time
from pathlib import Path

from .mavlink_link import connect, mavlink
from .rig import EMULATOR, VehicleRig


class ProvisionError(RuntimeError):
    """Provisioning failed (one line: what and why)."""


def ensure_key_file(cfg: VehicleRig, base: Path) -> bytes:
    """The rig's key; a missing ``signing_key_file`` is created with a new random key."""
    if cfg.signing_key_file and not cfg.signing_key_path(base).exists():
        path = cfg.signing_key_path(base)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(secrets.token_bytes(32).hex() + "\n")
    key = cfg.signing_key(base)
    if key is None:
        raise ProvisionError("the rig has no signing_key_hex or signing_key_file for this vehicle")
    return key


def _wait(conn, pred, timeout_s: float):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        msg = conn.recv_match(blocking=True, timeout=0.1)
        if msg is not None and pred(msg):
            return msg
    return None


def provision(cfg: VehicleRig, key: bytes, timeout_s: float = 15.0) -> str:
    """Put ``key`` on the autopilot at ``cfg.connection``; returns a one-line report."""
    if cfg.connection == EMULATOR:
        raise ProvisionError("'emulator' takes its key from the rig; provision a real autopilot")
    conn = connect(cfg.connection, baud=cfg.baud, source_system=cfg.gcs_system_id,
                   source_component=cfg.gcs_component_id, bind=cfg.bind_address or "127.0.0.1:0")
    try:
        def vehicle_hb(m):
            return (m.get_type() == "HEARTBEAT" and m.get_srcSystem() == cfg.system_id
                    and m.type != mavlink.MAV_TYPE_GCS)

        def hello():  # udpout: the autopilot learns our address from what we send
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)

        hello()
        hb = _wait(conn, lambda m: hello() or vehicle_hb(m), timeout_s)
        if hb is None:
            raise ProvisionError(f"no HEARTBEAT from system {cfg.system_id} within {timeout_s:g} s on "
                                 f"{cfg.connection}")
        if hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            raise ProvisionError("the vehicle is armed: disarm it first (ArduPilot ignores SETUP_SIGNING while armed)")
        stamp = int((time.time() - 1420070400) * 1e5)  # 10 us units since 2015-01-01, as MAVLink signing
        for _ in range(3):
            conn.mav.setup_signing_send(cfg.system_id, cfg.component_id, key, stamp)
            time.sleep(0.1)
        conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None, initial_timestamp=stamp + 1)
        good0 = conn.mav.signing.goodsig_count
        ok = _wait(conn, lambda m: hello() or (vehicle_hb(m) and conn.mav.signing.goodsig_count > good0), timeout_s)
        if ok is None:
            raise ProvisionError(f"no signed HEARTBEAT came back within {timeout_s:g} s: the autopilot did not "
                                 f"take the key (already signing with another one?)")
        if ok.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            raise ProvisionError("the vehicle armed during provisioning; check the key again disarmed")
        return f"system {cfg.system_id} on {cfg.connection}: signing key set and a signed HEARTBEAT checked"
    finally:
        conn.close()
