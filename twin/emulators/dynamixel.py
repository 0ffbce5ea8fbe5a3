"""A Dynamixel X-series servo (XM430 control table subset) on a pseudo-terminal, speaking
Protocol 2.0 (ROBOTIS e-Manual: packet FF FF FD 00 ID LEN_L LEN_H INST PARAMS CRC_L CRC_H,
byte stuffing FF FF FD -> FF FF FD FD, CRC-16 polynomial 0x8005).

Instructions: PING 0x01, READ 0x02, WRITE 0x03, REBOOT 0x08; status packets 0x55.
Registers: Model Number 0 (1020, XM430-W350), Operating Mode 11, Max/Min Position Limit
48/52, Torque Enable 64, Hardware Error Status 70, Profile Velocity 112, Goal Position
116, Moving 122, Present Current 126, Present Velocity 128, Present Position 132.
Writing Goal Position outside the limits is a data-limit error (status error 6), as on
the real servo. Writing EEPROM (< 64) with torque on is an access error (7).

Motion: constant speed (``twin.physics.servo.ServoModel.speed_rad_s``, or the Profile
Velocity when set) on the emulator's clock. Fault injection: ``block(angle_rad)``
makes the antenna jam there: Moving stays 1, Present Current climbs to the stall
current, and after ``overload_s`` the servo sets Hardware Error Status bit 5 (overload),
drops torque and flags the alert bit (0x80) in every status, until REBOOT.
"""

from __future__ import annotations

import math
import os
import pty
import select
import threading
import tty

from twin.physics.servo import ServoModel

CRC_TABLE = []
for _i in range(256):
    _c = _i << 8
    for _ in range(8):
        _c = ((_c << 1) ^ 0x8005) if _c & 0x8000 else (_c << 1)
    CRC_TABLE.append(_c & 0xFFFF)


def crc16(data: bytes) -> int:
    """Dynamixel Protocol 2.0 CRC (CRC-16/BUYPASS: poly 0x8005, init 0, no reflection)."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    return body.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    return body.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def packet(dxl_id: int, inst: int, params: bytes) -> bytes:
    """A complete Protocol 2.0 packet (header, stuffed params, CRC)."""
    p = stuff(bytes(params))
    length = len(p) + 3  # instruction + params + CRC
    head = bytes([0xFF, 0xFF, 0xFD, 0x00, dxl_id, length & 0xFF, length >> 8, inst]) + p
    crc = crc16(head)
    return head + bytes([crc & 0xFF, crc >> 8])


MODEL_XM430_W350 = 1020
TICKS_PER_REV = 4096
CURRENT_UNIT_MA = 2.69
VELOCITY_UNIT_RPM = 0.229
ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = range(1, 8)
ALERT = 0x80
OVERLOAD_BIT = 1 << 5


class DynamixelEmulator:
    """One servo on one pty. ``device`` is the slave path the driver opens. ``clock()``
    returns emulator seconds (simulated time); ``zero_ticks``/``direction`` as the rig's."""

    def __init__(self, clock, dxl_id: int = 1, model: ServoModel = ServoModel(), zero_ticks: int = 2048,
                 direction: int = 1, stall_current_ma: float = 1500.0, overload_s: float = 1.0) -> None:
        self.clock = clock
        self.id = dxl_id
        self.model = model
        self.zero_ticks, self.direction = zero_ticks, direction
        self.stall_current_ma, self.overload_s = stall_current_ma, overload_s
        self.regs = bytearray(147)
        self._set(0, 2, MODEL_XM430_W350)
        self._set(7, 1, dxl_id)
        self._set(11, 1, 3)
        self._set(48, 4, 4095)
        self._set(52, 4, 0)
        self.lock = threading.Lock()
        self._pos0 = float(zero_ticks)  # ticks at the start of the present move
        self._goal = float(zero_ticks)
        self._t0 = clock()
        self._blocked_ticks: float | None = None
        self._block_t = 0.0
        self._jam_since: float | None = None
        self.hw_error = 0
        self.packets = 0
        self.muted = False  # fault: no status packets at all (dead bus)
        self.master, slave = pty.openpty()
        tty.setraw(slave)
        self._slave = slave
        self.device = os.ttyname(slave)
        os.chmod(self.device, 0o666)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="dxl-emu", daemon=True)
        self._thread.start()

    # -- registers ------------------------------------------------------------------------
    def _set(self, addr: int, size: int, value: int) -> None:
        self.regs[addr:addr + size] = (int(value) & ((1 << (8 * size)) - 1)).to_bytes(size, "little")

    def _get(self, addr: int, size: int, signed: bool = False) -> int:
        return int.from_bytes(self.regs[addr:addr + size], "little", signed=signed)

    # -- motion (emulator time) -------------------------------------------------------------
    def _speed_ticks_s(self) -> float:
        pv = self._get(112, 4)
        if pv > 0:
            return pv * VELOCITY_UNIT_RPM / 60.0 * TICKS_PER_REV
        return self.model.speed_rad_s / (2 * math.pi) * TICKS_PER_REV

    def _free_position(self, t: float) -> float:
        span = self._goal - self._pos0
        if span == 0:
            return self._goal
        frac = min(max((t - self._t0) * self._speed_ticks_s() / abs(span), 0.0), 1.0)
        return self._pos0 + span * frac

    def _state(self, t: float) -> tuple[float, bool, float]:
        """(present ticks, moving, current mA) at emulator time ``t``; updates a jam."""
        pos = self._free_position(t)
        torque = bool(self.regs[64])
        if not torque:
            return self._pos0 if self.hw_error else pos, False, 0.0
        b = self._blocked_ticks
        if b is not None and self._t0 >= self._block_t and min(self._pos0, self._goal) <= b <= max(self._pos0, self._goal) and pos != self._pos0:
            passed = (pos - b) * (self._goal - self._pos0) >= 0
            if passed:
                if self._jam_since is None:
                    self._jam_since = self._t0 + abs(b - self._pos0) / self._speed_ticks_s()
                if t - self._jam_since >= self.overload_s:
                    self.hw_error |= OVERLOAD_BIT
                    self._set(70, 1, self.hw_error)
                    self.regs[64] = 0
                    self._pos0 = self._goal = b
                    return b, False, 0.0
                return b, True, self.stall_current_ma
        moving = pos != self._goal
        return pos, moving, (150.0 if moving else 20.0)

    def angle_at(self, t: float | None = None) -> float:
        """The antenna angle (rad, relative to the heading) at emulator time ``t``."""
        with self.lock:
            pos, _, _ = self._state(self.clock() if t is None else t)
        return (pos - self.zero_ticks) * self.direction * 2 * math.pi / TICKS_PER_REV

    def set_angle(self, angle_rad: float) -> None:
        """Put the antenna at ``angle_rad``, at rest (a resumed world's servo)."""
        with self.lock:
            self._pos0 = self._goal = float(round(self.zero_ticks + self.direction * angle_rad / (2 * math.pi)
                                                  * TICKS_PER_REV))
            self._t0 = self.clock()

    def block(self, angle_rad: float | None) -> None:
        """Jam the antenna at ``angle_rad`` (None: free it)."""
        with self.lock:
            self._blocked_ticks = None if angle_rad is None else (
                self.zero_ticks + self.direction * angle_rad / (2 * math.pi) * TICKS_PER_REV)
            self._jam_since = None
            self._block_t = self.clock()

    def _refresh(self, t: float) -> None:
        pos, moving, current = self._state(t)
        self._set(132, 4, int(round(pos)))
        self._set(122, 1, int(moving))
        self._set(126, 2, int(round(current / CURRENT_UNIT_MA)))
        self._set(128, 4, int(round(self._speed_ticks_s() * 60 / TICKS_PER_REV / VELOCITY_UNIT_RPM)) if moving else 0)
        self._set(70, 1, self.hw_error)

    # -- protocol ---------------------------------------------------------------------------
    def _status(self, error: int, params: bytes = b"") -> bytes:
        if self.hw_error:
            error |= ALERT
        return packet(self.id, 0x55, bytes([error]) + params)

    def handle(self, inst: int, params: bytes) -> bytes | None:
        """One instruction -> the status packet to send (None: no reply)."""
        t = self.clock()
        with self.lock:
            self._refresh(t)
            if inst == 0x01:  # PING: model number, firmware version
                return self._status(0, self.regs[0:2] + bytes([52]))
            if inst == 0x02:  # READ addr(2) len(2)
                if len(params) != 4:
                    return self._status(ERR_DATA_LENGTH)
                addr, n = int.from_bytes(params[:2], "little"), int.from_bytes(params[2:], "little")
                if addr + n > len(self.regs):
                    return self._status(ERR_ACCESS)
                return self._status(0, bytes(self.regs[addr:addr + n]))
            if inst == 0x03:  # WRITE addr(2) data
                if len(params) < 3:
                    return self._status(ERR_DATA_LENGTH)
                addr, data = int.from_bytes(params[:2], "little"), params[2:]
                return self._status(self._write(addr, data, t))
            if inst == 0x08:  # REBOOT: clears the hardware error, torque off
                self.hw_error = 0
                self.regs[64] = 0
                self._blocked_ticks = None if self._blocked_ticks is None else self._blocked_ticks
                self._jam_since = None
                return self._status(0)
            return self._status(ERR_INSTRUCTION)

    def _write(self, addr: int, data: bytes, t: float) -> int:
        if addr + len(data) > len(self.regs):
            return ERR_ACCESS
        if addr < 64 and self.regs[64]:
            return ERR_ACCESS  # EEPROM area locked while torque is on
        if addr <= 116 < addr + len(data) and len(data) >= 4 + (116 - addr):
            if self.hw_error:
                return ERR_RESULT_FAIL
            goal = int.from_bytes(data[116 - addr:120 - addr], "little", signed=True)
            if not self._get(52, 4, True) <= goal <= self._get(48, 4, True):
                return ERR_DATA_LIMIT
            pos, _, _ = self._state(t)
            self._pos0, self._goal, self._t0 = pos, float(goal), t
            self._jam_since = None
        if addr <= 64 < addr + len(data):
            if data[64 - addr] and self.hw_error:
                return ERR_RESULT_FAIL
            if not data[64 - addr]:
                pos, _, _ = self._state(t)
                self._pos0 = self._goal = pos  # torque off: it stays where it is
        self.regs[addr:addr + len(data)] = data
        return 0

    def _loop(self) -> None:
        buf = b""
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.master], [], [], 0.2)
                if not ready:
                    continue
                chunk = os.read(self.master, 4096)
            except (OSError, ValueError):
                return
            buf += chunk
            while True:
                i = buf.find(b"\xff\xff\xfd\x00")
                if i < 0:
                    buf = buf[-3:]
                    break
                buf = buf[i:]
                if len(buf) < 7:
                    break
                length = buf[5] | buf[6] << 8
                end = 7 + length
                if len(buf) < end:
                    break
                pkt, buf = buf[:end], buf[end:]
                if crc16(pkt[:-2]) != (pkt[-2] | pkt[-1] << 8):
                    if pkt[4] == self.id:
                        self._reply(self._status(ERR_CRC))
                    continue
                if pkt[4] != self.id:
                    continue  # another id or broadcast: not ours to answer
                self.packets += 1
                try:
                    reply = self.handle(pkt[7], unstuff(pkt[8:-2]))
                except Exception as exc:  # noqa: BLE001 - report, answer "result fail", keep serving
                    import sys

                    print(f"dynamixel emulator: {type(exc).__name__}: {exc}", file=sys.stderr)
                    reply = self._status(ERR_RESULT_FAIL)
                if reply is not None and not self.muted:
                    self._reply(reply)

    def _reply(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except OSError:
            pass

    def close(self) -> None:
        self._stop.set()
        for fd in (self._slave, self.master):
            try:
                os.close(fd)
            except OSError:
                pass
