"""The antenna servo: a Dynamixel X-series (XM430 control table) over Protocol 2.0, with
ROBOTIS' dynamixel-sdk.

Control table (XM430-W350, e-Manual): Operating Mode 11 (3 = position), Max Position
Limit 48 and Min Position Limit 52 (4 bytes, EEPROM), Torque Enable 64, Hardware Error
Status 70 (bit 5 overload, 2 overheating, 0 input voltage, 3 encoder, 4 electrical shock),
Profile Velocity 112 (4, 0.229 rpm), Goal Position 116 (4), Moving 122, Present Current
126 (2, signed, 2.69 mA), Present Position 132 (4, signed). One READ of 14 bytes from
122 gets Moving .. Present Position in one transaction.

Angles: radians counter-clockwise (seen from above) relative to the robot's heading;
``ticks = zero_ticks + direction * angle / 2 pi * ticks_per_rev``. The rig's limits
(cable wrap) are written to the servo's position limits as well, so the servo refuses a
goal beyond them even if this code had a bug.

Stall: the move ends with ``ServoStall`` when the servo raises an overload (or any)
hardware error, when it stops short of the goal (not Moving, or Present Current above
``stall_current_ma`` without progress) for ``stall_s``, or after ``move_timeout_s``.
A transaction unanswered within ``io_timeout_s`` fails the move with ``DeviceTimeout``.
"""

from __future__ import annotations

import math
from typing import Callable

import simpy

from .bridge import Bridge
from .errors import DeviceError, DeviceTimeout, ServoStall
from .rig import ServoRig

ADDR_MODEL_NUMBER = 0
ADDR_OPERATING_MODE = 11
ADDR_MAX_POSITION_LIMIT = 48
ADDR_MIN_POSITION_LIMIT = 52
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR = 70
ADDR_PROFILE_VELOCITY = 112
ADDR_GOAL_POSITION = 116
ADDR_MOVING = 122
ADDR_PRESENT_CURRENT = 126
ADDR_PRESENT_POSITION = 132
FEEDBACK_LEN = 14  # 122 .. 135
POSITION_MODE = 3
RETRIES = 3  # a status packet lost to line noise is retried, then it is a timeout
CURRENT_UNIT_MA = 2.69
HW_ERROR_BITS = {0: "input voltage", 2: "overheating", 3: "motor encoder", 4: "electrical shock", 5: "overload"}


def _signed(value: int, bits: int) -> int:
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


def hw_error_text(bits: int) -> str:
    return ", ".join(name for b, name in HW_ERROR_BITS.items() if bits & (1 << b)) or "none"


def _port_handler(device: str, min_timeout_ms: float):
    """dynamixel-sdk's PortHandler, with two changes: reads wait up to 1 ms for data
    instead of spinning (the SDK polls a timeout=0 port: it burns a core and starves other
    threads), and a floor on the status-packet timeout (``packet_timeout_ms``)."""
    from dynamixel_sdk import PortHandler

    class Port(PortHandler):
        def setupPort(self, cflag_baud):
            ok = super().setupPort(cflag_baud)
            self.ser.timeout = 0.001
            return ok

        def setPacketTimeout(self, packet_length):
            super().setPacketTimeout(packet_length)
            self.packet_timeout = max(self.packet_timeout, min_timeout_ms)

    return Port(device)


class DxlBus:
    """Blocking register access to one servo (runs on the servo's worker thread)."""

    def __init__(self, cfg: ServoRig) -> None:
        from dynamixel_sdk import PacketHandler

        self.cfg = cfg
        self.port = _port_handler(cfg.port, cfg.packet_timeout_ms)
        if not self.port.openPort():
            raise DeviceError(f"cannot open {cfg.port}")
        if not self.port.setBaudRate(cfg.baud):
            raise DeviceError(f"cannot set {cfg.baud} baud on {cfg.port}")
        self.pk = PacketHandler(2.0)

    def _check(self, result: int, error: int, what: str) -> int:
        from dynamixel_sdk import COMM_SUCCESS
        from dynamixel_sdk.robotis_def import COMM_RX_TIMEOUT

        if result == COMM_RX_TIMEOUT:
            raise DeviceTimeout(f"servo {self.cfg.id}: {what}: no status packet")
        if result != COMM_SUCCESS:
            raise DeviceError(f"servo {self.cfg.id}: {what}: {self.pk.getTxRxResult(result)}")
        if error & 0x7F:
            raise DeviceError(f"servo {self.cfg.id}: {what}: {self.pk.getRxPacketError(error)}")
        return error

    def _retry(self, fn, *args):
        """One transaction, retried up to ``RETRIES`` times on a lost or corrupt status packet."""
        from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_RX_TIMEOUT

        for _ in range(RETRIES):
            out = fn(self.port, self.cfg.id, *args)
            result = out[-2]
            if result not in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT):
                return out
            self.port.clearPort()
        return out

    def write(self, addr: int, size: int, value: int) -> int:
        fn = {1: self.pk.write1ByteTxRx, 2: self.pk.write2ByteTxRx, 4: self.pk.write4ByteTxRx}[size]
        result, error = self._retry(fn, addr, int(value) & ((1 << (8 * size)) - 1))
        return self._check(result, error, f"write {addr}")

    def read(self, addr: int, size: int) -> int:
        fn = {1: self.pk.read1ByteTxRx, 2: self.pk.read2ByteTxRx, 4: self.pk.read4ByteTxRx}[size]
        value, result, error = self._retry(fn, addr)
        self._check(result, error, f"read {addr}")
        return value

    def feedback(self) -> tuple[bool, float, int, int]:
        """(moving, present current mA, present position ticks, error byte of the status)."""
        data, result, error = self._retry(self.pk.readTxRx, ADDR_MOVING, FEEDBACK_LEN)
        self._check(result, error, "read feedback")
        b = bytes(data)
        moving = bool(b[0])
        current = _signed(int.from_bytes(b[4:6], "little"), 16) * CURRENT_UNIT_MA
        position = _signed(int.from_bytes(b[10:14], "little"), 32)
        return moving, current, position, error

    def setup(self, min_ticks: int, max_ticks: int, profile_velocity: int) -> int:
        """Ping, torque off, position mode, limits, profile velocity, torque on.
        Returns the model number."""
        model, result, error = self.pk.ping(self.port, self.cfg.id)
        self._check(result, error, "ping")
        self.write(ADDR_TORQUE_ENABLE, 1, 0)
        self.write(ADDR_OPERATING_MODE, 1, POSITION_MODE)
        self.write(ADDR_MIN_POSITION_LIMIT, 4, min_ticks)
        self.write(ADDR_MAX_POSITION_LIMIT, 4, max_ticks)
        self.write(ADDR_PROFILE_VELOCITY, 4, profile_velocity)
        self.write(ADDR_TORQUE_ENABLE, 1, 1)
        return model

    def reboot(self) -> None:
        result, error = self.pk.reboot(self.port, self.cfg.id)
        self._check(result, error, "reboot")

    def close(self) -> None:
        try:
            self.write(ADDR_TORQUE_ENABLE, 1, 0)
            self.port.closePort()
        except Exception:  # noqa: BLE001 - the port may be gone already
            pass


class DynamixelServo:
    """``twin.devices.Servo`` on a Dynamixel. ``setup()`` must run (event) before use."""

    def __init__(self, bridge: Bridge, cfg: ServoRig, report: Callable[[str, str], None] | None = None,
                 name: str = "servo") -> None:
        self.bridge, self.env, self.cfg, self.name = bridge, bridge.env, cfg, name
        self.report = report or (lambda level, text: None)
        self.min_angle_rad = math.radians(cfg.min_deg)
        self.max_angle_rad = math.radians(cfg.max_deg)
        self.worker = bridge.worker(f"dxl{cfg.id}")
        self._bus: DxlBus | None = None
        self._angle = 0.0
        self.current_ma = 0.0
        self.hw_error = 0
        self.stalls = 0
        self.model: int | None = None
        lo, hi = sorted((self.ticks(self.min_angle_rad), self.ticks(self.max_angle_rad)))
        if lo < 0 or hi > 4095:
            raise DeviceError(f"servo limits {cfg.min_deg:g}..{cfg.max_deg:g} deg do not fit one turn "
                              f"about zero_ticks {cfg.zero_ticks} (ticks {lo}..{hi})")
        self._limits = (lo, hi)
        bridge.on_close(self._close)

    # -- conversions -----------------------------------------------------------------
    def ticks(self, angle_rad: float) -> int:
        return int(round(self.cfg.zero_ticks + self.cfg.direction * angle_rad / (2 * math.pi) * self.cfg.ticks_per_rev))

    def angle_of(self, ticks: int) -> float:
        return (ticks - self.cfg.zero_ticks) * self.cfg.direction * 2 * math.pi / self.cfg.ticks_per_rev

    # -- blocking helpers on the worker ---------------------------------------------------
    def _io(self, fn, *args, what: str) -> simpy.Event:
        return self.bridge.call(self.worker, fn, *args, timeout_s=self.cfg.io_timeout_s, what=f"servo {what}")

    def _open_and_setup(self) -> tuple[int, float]:
        if self._bus is None:
            self._bus = DxlBus(self.cfg)
        model = self._bus.setup(*self._limits, self.cfg.profile_velocity)
        return model, self.angle_of(_signed(self._bus.read(ADDR_PRESENT_POSITION, 4), 32))

    def _close(self) -> None:
        if self._bus is not None:
            bus = self._bus
            self.worker.submit(bus.close)

    def setup(self) -> simpy.Event:
        """Event: open the port, configure the servo, read where it is (value: model number)."""
        def proc():
            ev = self.bridge.call(self.worker, self._open_and_setup, timeout_s=max(5 * self.cfg.io_timeout_s, 2.0),
                                  what="servo setup")
            self.model, self._angle = yield ev
            return self.model

        return self.env.process(proc())

    # -- the device interface ----------------------------------------------------------
    def angle(self) -> float:
        return self._angle

    def rotate_to(self, angle_rad: float) -> simpy.Event:
        return self.env.process(self._move(float(angle_rad)))

    def _move(self, angle_rad: float):
        cfg = self.cfg
        target = min(max(angle_rad, self.min_angle_rad), self.max_angle_rad)
        goal = self.ticks(target)
        tol = max(1, int(round(math.radians(cfg.tolerance_deg) / (2 * math.pi) * cfg.ticks_per_rev)))
        if self.hw_error:
            # recover from a previous overload: REBOOT clears the error, torque back on
            yield self._io(self._bus.reboot, what="reboot")
            yield self.env.timeout(0.5)
            yield self._io(self._open_and_setup, what="setup")
            self.hw_error = 0
        yield self._io(self._bus.write, ADDR_GOAL_POSITION, 4, goal, what="goal position")
        t0 = self.env.now
        best, since = None, self.env.now
        while True:
            yield self.env.timeout(cfg.poll_s)
            moving, current, present, error = yield self._io(self._bus.feedback, what="feedback")
            self._angle, self.current_ma = self.angle_of(present), current
            if error & 0x80:  # hardware alert: read which
                self.hw_error = yield self._io(self._bus.read, ADDR_HARDWARE_ERROR, 1, what="hardware error")
                raise self._stall(target, f"hardware error: {hw_error_text(self.hw_error)}")
            off = abs(present - goal)
            if off <= tol and not moving:
                break
            if best is None or off < best - tol:
                best, since = off, self.env.now  # progress
            elif self.env.now - since >= cfg.stall_s and (not moving or abs(current) >= cfg.stall_current_ma):
                raise self._stall(target, f"stopped {math.degrees(self.angle_of(present) - target):+.1f} deg "
                                          f"from the goal, current {current:.0f} mA")
            if self.env.now - t0 > cfg.move_timeout_s:
                raise self._stall(target, f"move not finished in {cfg.move_timeout_s:g} s")
        if cfg.settle_s > 0:
            yield self.env.timeout(cfg.settle_s)
        return self._angle

    def _stall(self, target: float, detail: str) -> ServoStall:
        self.stalls += 1
        text = f"{self.name}: stalled on the way to {math.degrees(target):.0f} deg: {detail}"
        self.report("error", text)
        return ServoStall(text, self._angle, detail)
