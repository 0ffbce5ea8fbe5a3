"""Power draw of the robot's components and its Li-ion battery pack.

Watts, watt-hours, seconds, volts, amperes, ohms. Thesis ch 2: "approximately a six hour
battery life", coverage runs "up to 6 km". The defaults below give 6.0 h (boat) and 6.1 h
(rover) on the reference mission of ``tests/test_physics_battery.py``: 6 h with 6 km
driven at 1 m/s in 100 m legs, a 90 deg turn before each, bearings (servo sweeping half
the time) the rest of the time, receiver and laptop always on.

Propulsion. Boat: ``P = p0 + k v^3`` while driving (hull resistance ~ v^2 at these
displacement speeds, Froude number ~0.2); ``k = 60 W/(m/s)^3`` and ``p0 = 10 W`` (motor
controllers) give 70 W at 1 m/s: ~20 N of hull, appendage and windage resistance at
~28 % wire-to-water efficiency of small electric thrusters (engineering assumption for a
2 m QBoat-class hull). Rover: ``P = p0 + c1 v``; rolling resistance on snowy ice
``Crr ~ 0.04`` on ~70 kg (Husky + payload) is ~27 N, at ~40 % drivetrain efficiency
``c1 = 70 W/(m/s)``, ``p0 = 50 W`` (drivers, gearbox, skid-steer scrub): 120 W at 1 m/s
(assumption). Turning in place: 30 W (boat, differential thrust), 100 W (rover,
skid-steer scrub).

Other loads (assumptions, ch 2 hardware): laptop 25 W, SignalHound BB60A spectrum
analyzer ~10 W (USB 3.0 powered), GPS + compass + motor board 3 W, antenna servo 5 W
while sweeping / 0.5 W holding, radio 0.5 W idle + 1.5 W while transmitting.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

# Li-ion (NMC) open-circuit voltage per cell against state of charge: a typical curve,
# piecewise linear (engineering approximation of published NMC 18650 curves).
OCV_SOC = np.array([0.0, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00])
OCV_CELL_V = np.array([3.00, 3.30, 3.45, 3.55, 3.62, 3.68, 3.74, 3.80, 3.87, 3.95, 4.05, 4.20])
CUTOFF_TOL_S = 1e-6  # a cut-off this close after a draw's end is taken as reached
_SOC, _OCV = OCV_SOC.tolist(), OCV_CELL_V.tolist()


def _interp(x: float, xs: list[float], ys: list[float]) -> float:
    """Scalar np.interp (clamped) without array overhead."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    k = bisect_right(xs, x) - 1
    return ys[k] + (ys[k + 1] - ys[k]) * (x - xs[k]) / (xs[k + 1] - xs[k])


@dataclass(frozen=True)
class PowerModel:
    """Per-component electrical draw of one robot, watts."""

    prop_base_w: float  # drive electronics, whenever a drive phase is active
    prop_lin_w_per_mps: float  # rolling-resistance term c1 * v
    prop_cubic_w_per_mps3: float  # hydrodynamic term k * v^3
    turn_w: float  # turning in place
    computer_w: float = 25.0
    receiver_w: float = 10.0
    sensors_w: float = 3.0
    servo_moving_w: float = 5.0
    servo_idle_w: float = 0.5
    radio_idle_w: float = 0.5
    radio_tx_w: float = 1.5  # on top of idle, while transmitting

    def propulsion_w(self, speed_mps):
        """Propulsion draw at ``speed_mps`` (scalar or array); 0 at rest."""
        v = np.asarray(speed_mps, dtype=float)
        p = np.where(v > 0, self.prop_base_w + self.prop_lin_w_per_mps * v
                     + self.prop_cubic_w_per_mps3 * v**3, 0.0)
        return float(p) if p.ndim == 0 else p

    def hotel_w(self, receiver_on: bool = True, servo_moving: bool = False,
                transmitting: bool = False) -> float:
        """Everything but propulsion: computer, sensors, receiver, servo, radio."""
        return (self.computer_w + self.sensors_w
                + (self.receiver_w if receiver_on else 0.0)
                + (self.servo_moving_w if servo_moving else self.servo_idle_w)
                + self.radio_idle_w + (self.radio_tx_w if transmitting else 0.0))

    def motion_energy_j(self, speed_integrals) -> float:
        """Exact propulsion + turning energy, joules, from
        ``MotionPlan.speed_integrals()`` = [turning_s, moving_s, int v, int v^2, int v^3]."""
        turn_s, move_s, i1, _i2, i3 = (float(x) for x in speed_integrals)
        return (self.turn_w * turn_s + self.prop_base_w * move_s
                + self.prop_lin_w_per_mps * i1 + self.prop_cubic_w_per_mps3 * i3)

    def motion_power_w(self, speed_integrals) -> float:
        """Mean propulsion + turning power over the integrated interval, watts."""
        turn_s, move_s = float(speed_integrals[0]), float(speed_integrals[1])
        t = turn_s + move_s
        return self.motion_energy_j(speed_integrals) / t if t > 0 else 0.0


BOAT_POWER = PowerModel(prop_base_w=10.0, prop_lin_w_per_mps=0.0,
                        prop_cubic_w_per_mps3=60.0, turn_w=30.0)
ROVER_POWER = PowerModel(prop_base_w=50.0, prop_lin_w_per_mps=70.0,
                         prop_cubic_w_per_mps3=0.0, turn_w=100.0)
BOAT_CAPACITY_WH = 380.0  # 4S Li-ion, 14.4 V x 26.4 Ah (e.g. 4S10P of 2.65 Ah 18650s)
ROVER_CAPACITY_WH = 480.0  # 7S Li-ion, 25.2 V x 19 Ah: the Husky's 24 V, 20 Ah class


class Battery:
    """Li-ion pack: energy bookkeeping, OCV - I R terminal voltage, analytic cut-off.

    ``capacity_wh``: energy deliverable at the terminals from full to 0 % SOC.
    ``cutoff_soc``: SOC at which the BMS / controller declares the pack empty (5 %).
    ``cutoff_v``: pack terminal voltage cut-off (default 3.0 V per cell); under heavy draw
    it triggers before ``cutoff_soc``. ``internal_resistance_ohm``: pack resistance
    (0.05 ohm: ~40 mohm 18650 cells, 4 in series / 10 in parallel, plus wiring).
    I^2 R heat shows in the voltage but is not charged to the SOC (< 2 % at these loads).
    """

    def __init__(self, capacity_wh: float, cells_series: int = 4, cutoff_soc: float = 0.05,
                 cutoff_v: float | None = None, internal_resistance_ohm: float = 0.05,
                 soc0: float = 1.0):
        if capacity_wh <= 0 or not 0 <= cutoff_soc < 1 or not 0 < soc0 <= 1:
            raise ValueError("capacity_wh > 0, 0 <= cutoff_soc < 1, 0 < soc0 <= 1 required")
        self.capacity_wh = float(capacity_wh)
        self.cells_series = int(cells_series)
        self.cutoff_soc = float(cutoff_soc)
        self.cutoff_v = 3.0 * self.cells_series if cutoff_v is None else float(cutoff_v)
        self.r_ohm = float(internal_resistance_ohm)
        self._e_j = soc0 * self.capacity_wh * 3600.0  # remaining, joules
        self._e0_j = self._e_j
        self._cutoff: dict[float, tuple[float, float]] = {}  # draw (W) -> (cut-off SOC, its energy J)
        self.empty = self.soc <= self.cutoff_soc

    # ------------------------------------------------------------------ state
    @property
    def soc(self) -> float:
        """State of charge, 0..1."""
        return self._e_j / (self.capacity_wh * 3600.0)

    @property
    def energy_wh(self) -> float:
        """Remaining energy to 0 % SOC, Wh."""
        return self._e_j / 3600.0

    @property
    def energy_used_wh(self) -> float:
        return (self._e0_j - self._e_j) / 3600.0

    @property
    def usable_wh(self) -> float:
        """Energy from full to ``cutoff_soc`` at light load, Wh."""
        return self.capacity_wh * (1.0 - self.cutoff_soc)

    def ocv(self, soc: float | None = None) -> float:
        """Open-circuit pack voltage at ``soc`` (default: present SOC), volts."""
        s = self.soc if soc is None else soc
        return self.cells_series * _interp(float(s), _SOC, _OCV)

    def voltage(self, power_w: float = 0.0, soc: float | None = None) -> float:
        """Terminal voltage while delivering ``power_w``: V = OCV - R P / V, volts
        (the upper root; OCV / 2 when the pack cannot deliver that power)."""
        e = self.ocv(soc)
        disc = e * e - 4.0 * self.r_ohm * max(power_w, 0.0)
        return 0.5 * (e + math.sqrt(disc)) if disc > 0 else 0.5 * e

    def current(self, power_w: float) -> float:
        """Pack current at ``power_w``, amperes."""
        return max(power_w, 0.0) / self.voltage(power_w)

    def cutoff_soc_at(self, power_w: float) -> float:
        """SOC at which the pack reaches cut-off while delivering ``power_w`` (a function
        of the draw alone: the last few draws' values are kept)."""
        return self._cutoff_at(power_w)[0]

    def _cutoff_at(self, power_w: float) -> tuple[float, float]:
        """(cut-off SOC, remaining energy at cut-off J) at ``power_w``, kept per draw."""
        got = self._cutoff.get(power_w)
        if got is None:
            if len(self._cutoff) > 64:
                self._cutoff.clear()
            s = self._cutoff_soc_at(power_w)
            got = self._cutoff[power_w] = (s, s * self.capacity_wh * 3600.0)
        return got

    def _cutoff_soc_at(self, power_w: float) -> float:
        vc = self.cutoff_v
        need = (vc + self.r_ohm * max(power_w, 0.0) / vc) / self.cells_series  # OCV per cell
        if need >= OCV_CELL_V[-1]:
            return 1.0
        s_v = _interp(need, _OCV, _SOC)
        return max(self.cutoff_soc, s_v)

    def time_to_cutoff(self, power_w: float) -> float:
        """Seconds until cut-off at constant ``power_w`` (inf if no draw, 0 if empty)."""
        if self.empty:
            return 0.0
        if power_w <= 0:
            return math.inf
        return max(self._e_j - self._cutoff_at(power_w)[1], 0.0) / power_w

    def draw(self, power_w: float, dt_s: float) -> float:
        """Deliver ``power_w`` for ``dt_s``; returns the seconds actually delivered
        (< ``dt_s`` when cut-off came first, after which ``empty`` is True). A cut-off
        within ``CUTOFF_TOL_S`` after ``dt_s`` counts as reached, so a world that ends a
        step at ``now + time_to_cutoff(p)`` sees ``empty`` despite float rounding."""
        if dt_s <= 0:
            return 0.0
        if power_w <= 0:
            return float(dt_s)
        if self.empty:
            return 0.0
        t_cut = self.time_to_cutoff(power_w)
        if t_cut <= dt_s + CUTOFF_TOL_S:
            self._e_j -= power_w * t_cut
            self.empty = True
            return min(t_cut, float(dt_s))
        self._e_j -= power_w * dt_s
        return float(dt_s)

    def draw_energy(self, energy_j: float, dt_s: float) -> float:
        """Deliver ``energy_j`` spread evenly over ``dt_s`` (e.g. a motion phase's exact
        energy); returns the seconds delivered as ``draw``."""
        return self.draw(energy_j / dt_s, dt_s) if dt_s > 0 else 0.0


def boat_battery(**kw) -> Battery:
    """The default boat pack: 380 Wh, 4S."""
    return Battery(kw.pop("capacity_wh", BOAT_CAPACITY_WH), **{"cells_series": 4, **kw})


def rover_battery(**kw) -> Battery:
    """The default rover pack: 480 Wh, 7S (Husky 24 V class)."""
    return Battery(kw.pop("capacity_wh", ROVER_CAPACITY_WH),
                   **{"cells_series": 7, "internal_resistance_ohm": 0.08, **kw})
