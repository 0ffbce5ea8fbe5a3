"""How a mission ends on the vehicle: arming refused by the autopilot ends it with the
autopilot's reason; any end leaves the vehicle in HOLD and disarmed (HIL, emulator)."""

from __future__ import annotations

from pathlib import Path

from twin.emulators.hil import run_hil
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario

SCENARIO = Path(__file__).parent / "data" / "hil.yaml"


def test_refused_arming_ends_the_mission_with_the_autopilots_reason_and_leaves_it_disarmed():
    sink = ListSink()
    seen = {}

    def refuse(session):
        session.vehicles["boat1"].arming_refusal = "Arm: Battery 1 below minimum arming voltage"

    def inspect(session):
        emu = session.vehicles["boat1"]
        seen.update(mode=emu.mode, armed=emu.armed, received=dict(emu.received))

    summary = run_hil(load_scenario(SCENARIO), factor=0.05, telemetry=Telemetry([sink]), until_s=300.0,
                      faults=[(0.0, refuse)], inspect=inspect)
    why = summary["aborted"]
    assert why.startswith("VehicleRefused: arming refused by the autopilot (FAILED)")
    assert "Arm: Battery 1 below minimum arming voltage" in why
    r = summary["robots"]["boat1"]
    assert r["autopilot"]["refusals"] and "below minimum arming voltage" in r["autopilot"]["refusals"][0]
    assert "Arm: Battery 1 below minimum arming voltage" in r["autopilot"]["statustext"]
    assert r["autopilot"]["end"] == {"mode": "HOLD", "armed": False, "link_up": True}
    assert seen["mode"] == 4 and seen["armed"] is False  # what the emulated autopilot was left in
    assert summary["tags"]["a"]["reason"] == why  # the user reads why nothing was localized
    logs = [r["text"] for r in sink.records if r["kind"] == "log"]
    assert any("mission aborted: VehicleRefused" in t for t in logs)
    assert any("autopilot says: Arm: Battery 1" in t for t in logs)
    # the driver asked for its message rates and read the failsafe parameters at bring-up
    assert seen["received"]["PARAM_REQUEST_READ"] >= 4 and seen["received"]["COMMAND_LONG"] >= 6
