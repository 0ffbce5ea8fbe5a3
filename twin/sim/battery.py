"""Simulated battery gauge: state of charge, voltage under the present load."""

from __future__ import annotations

from twin.devices import BatteryState


class SimBattery:
    def __init__(self, body) -> None:
        self.body = body

    def state(self) -> BatteryState:
        """The gauge reading now. Read-only: reading it never changes the energy
        bookkeeping, so a recorded run (more readings) ends bit for bit as an unrecorded one."""
        return self.body.battery_state()
