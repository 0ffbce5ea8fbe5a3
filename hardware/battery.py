"""Battery state from the vehicle's telemetry: BATTERY_STATUS, else SYS_STATUS.

BATTERY_STATUS: ``battery_remaining`` (%, -1 unknown), ``voltages`` (mV per cell,
UINT16_MAX unused), ``current_battery`` (cA, -1 unknown), ``energy_consumed`` (hJ, -1
unknown). SYS_STATUS: ``voltage_battery`` (mV), ``current_battery`` (cA),
``battery_remaining`` (%). Energy used: the autopilot's figure when it reports one,
else integrated from voltage x current.
"""

from __future__ import annotations

import math

from twin.devices import BatteryState

from .rig import BatteryRig


class MavlinkBattery:
    """``twin.devices.Battery`` fed by the vehicle driver's message hub."""

    def __init__(self, vehicle, cfg: BatteryRig) -> None:
        self.env = vehicle.env
        self.cfg = cfg
        self.soc = math.nan
        self.voltage_v = math.nan
        self.current_a = 0.0
        self.energy_used_wh = 0.0
        self._autopilot_energy = False
        self._last_t: float | None = None
        self.updated_s: float | None = None
        vehicle.listeners.append(self.on_message)

    def on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "BATTERY_STATUS":
            cells = [v for v in msg.voltages if v != 65535]
            if cells:
                self.voltage_v = sum(cells) / 1000.0
            if msg.current_battery >= 0:
                self.current_a = msg.current_battery / 100.0
            if msg.battery_remaining >= 0:
                self.soc = msg.battery_remaining / 100.0
            if msg.energy_consumed >= 0:
                self.energy_used_wh = msg.energy_consumed * 100.0 / 3600.0
                self._autopilot_energy = True
        elif kind == "SYS_STATUS":
            if msg.voltage_battery not in (0, 65535):
                self.voltage_v = msg.voltage_battery / 1000.0
            if msg.current_battery >= 0:
                self.current_a = msg.current_battery / 100.0
            if msg.battery_remaining >= 0:
                self.soc = msg.battery_remaining / 100.0
        else:
            return
        now = float(self.env.now)
        if not self._autopilot_energy and self._last_t is not None and math.isfinite(self.voltage_v):
            self.energy_used_wh += self.voltage_v * self.current_a * (now - self._last_t) / 3600.0
        self._last_t = now
        self.updated_s = now

    def state(self) -> BatteryState:
        soc = self.soc if math.isfinite(self.soc) else 1.0  # unknown until the first report
        v = self.voltage_v if math.isfinite(self.voltage_v) else 0.0
        return BatteryState(soc=soc, voltage_v=v, power_w=v * self.current_a,
                            energy_used_wh=self.energy_used_wh, empty=soc <= self.cfg.empty_soc)
