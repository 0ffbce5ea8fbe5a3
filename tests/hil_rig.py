"""The default HIL rig with a wall-clock margin on servo round trips (pty transactions
on a busy shared machine), for HIL tests that are about something else."""

from __future__ import annotations

import dataclasses

from hardware.rig import load_rig
from twin.emulators.hil import DEFAULT_RIG


def patient_rig(io_timeout_s: float = 20.0):
    rig = load_rig(DEFAULT_RIG)
    r0 = rig.robots[0]
    rig.robots[0] = dataclasses.replace(r0, servo=dataclasses.replace(r0.servo, io_timeout_s=io_timeout_s))
    return rig
