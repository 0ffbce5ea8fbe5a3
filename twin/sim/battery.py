"""Simulated battery gauge: state of charge, voltage under the present load."""

from __future__ import annotations

from twin.devices import BatteryState


class SimBattery:
    def __init__(self, body) -> None:
        self.body = body

    def state(self) -> BatteryState:
        body = self.body
        body.set_load("_gauge", 0.0)  # integrate up to now
        b = body.battery
        p = body.total_power_w
        return BatteryState(float(b.soc), float(b.voltage(p)), p, float(b.energy_used_wh), bool(b.empty))
