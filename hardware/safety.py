"""Safety on real hardware, independent of the controller: return home on low battery.

(The geofence check before every goto and HOLD on link loss live in the vehicle driver,
``hardware.mavlink_vehicle``.) ``BatteryGuard`` watches each robot's battery; at or below
the robot's ``reserve_soc`` it takes the vehicle from the controller: the running goto
ends with reason "battery low", later gotos are refused with it, and the guard drives home
itself and holds there.
"""

from __future__ import annotations

from twin.devices import GotoResult


class GuardedVehicle:
    """The controller's view of a vehicle: refuses gotos once the guard has taken over."""

    def __init__(self, vehicle) -> None:
        self.inner = vehicle
        self.locked_reason: str | None = None

    def goto(self, x_m: float, y_m: float):
        if self.locked_reason:
            ev = self.inner.env.event()
            ev.succeed(GotoResult(False, self.locked_reason))
            return ev
        return self.inner.goto(x_m, y_m)

    def stop(self):
        return self.inner.stop()

    def pose(self):
        return self.inner.pose()

    def __getattr__(self, name):
        return getattr(self.inner, name)


def battery_guard(env, robot, guarded: GuardedVehicle, reserve_soc: float, report, period_s: float = 5.0):
    """SimPy process: at ``reserve_soc`` take over and return home."""
    while True:
        yield env.timeout(period_s)
        soc = robot.battery.state().soc
        if soc <= reserve_soc:
            break
    guarded.locked_reason = "battery low"
    report("warn", f"{robot.name}: battery at {100 * soc:.0f} % (reserve {100 * reserve_soc:.0f} %): returning home")
    inner = guarded.inner
    inner._end_goto("battery low")
    res = yield inner.goto(*robot.home_xy_m)
    yield inner.stop()
    report("info" if res.reached else "error",
           f"{robot.name}: {'home, holding' if res.reached else 'could not return home: ' + res.reason}")
