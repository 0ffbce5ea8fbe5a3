"""Closed forms of the pursuit-evasion chapters (thesis 10 and 11), unit step, radians.

Distances are in steps (both players move at most 1 a turn); ``r`` is the capture radius
and ``alpha`` the largest bearing offset the evader may apply.

Reconstructions (the thesis text is a PDF conversion):

* Eq 10.2 prints ``rho = pi - asin((1 - 1/T_alpha) sin alpha)``, an obtuse angle, while the
  text calls rho "an acute angle less than alpha" and Eq 10.4/10.8 use the triangle
  e(0), p*(T), e(T) with the angle pi - alpha at p*(T).  The angles of that triangle sum
  to pi: rho = pi - (pi - alpha) - asin((1 - 1/T_alpha) sin alpha), i.e.
  ``rho = alpha - asin((1 - 1/T_alpha) sin alpha)`` (law of sines), which is what
  ``departure_angle`` returns; it closes Eq 10.8 exactly (tested).
* Corollary 1's rate 1/cos(alpha/2) - 1 equals Theorem 10.1's sqrt(2/(1+cos alpha)) - 1.
* Theorem 11.1 (Eq 11.4, 11.12) with the evader's separation ``d`` a free parameter,
  d > r / sin(alpha/3); Theorem 11.2 fixes d = r / sin(alpha/6) (phi = alpha/6), which
  ``evader_win_radius`` uses by default.  Eq 11.13 is printed for r = 1 with a sign
  error (its numerator 1 - 2 sec(alpha/2) is negative); the radius here is Eq 11.12
  evaluated directly.
"""

from __future__ import annotations

import math


def _check_alpha(alpha: float, top: float = math.pi / 2) -> None:
    if not 0.0 < alpha <= top:
        raise ValueError(f"alpha must be in (0, {top:.4g}] rad, got {alpha}")


def corollary_rate(alpha: float) -> float:
    """gamma = 1/cos(alpha/2) - 1: separation gained per turn (Corollary 1, Eq 10.11)."""
    _check_alpha(alpha)
    return 1.0 / math.cos(alpha / 2.0) - 1.0


def round_factor(alpha: float) -> float:
    """T_alpha = (1 - sqrt(1/(2 + 2 cos alpha)))^-1 (Eq 10.1): round length / d(0)."""
    _check_alpha(alpha)
    return 1.0 / (1.0 - math.sqrt(1.0 / (2.0 + 2.0 * math.cos(alpha))))


def departure_angle(alpha: float, t_alpha: float | None = None) -> float:
    """rho = alpha - asin((1 - 1/T_alpha) sin alpha) (Eq 10.2 reconstructed, see module)."""
    t_alpha = round_factor(alpha) if t_alpha is None else t_alpha
    return alpha - math.asin((1.0 - 1.0 / t_alpha) * math.sin(alpha))


def growth_factor(alpha: float, t_alpha: float | None = None) -> float:
    """eta = d(T)/d(0) of one round (Eq 10.9)."""
    t = round_factor(alpha) if t_alpha is None else t_alpha
    c = math.cos(alpha)
    return math.sqrt(c * c * (t - 1.0) ** 2 + 2.0 * t - 1.0) - c * (t - 1.0)


def pursuer_win_radius(alpha: float, r: float) -> float:
    """Theorem 11.3: the 11.1.2 pursuer captures in arenas of radius <= r / tan(alpha)
    (needs 0 < alpha <= pi/4 and step <= r / sqrt(2))."""
    _check_alpha(alpha, math.pi / 4)
    return r / math.tan(alpha)


def default_separation(alpha: float, r: float) -> float:
    """Theorem 11.2's choice of the evader's Phase-1 separation: d = r / sin(alpha/6)."""
    _check_alpha(alpha)
    return r / math.sin(alpha / 6.0)


def home_radius(alpha: float, r: float, d: float | None = None) -> float:
    """R_alpha of Eq 11.4: radius of the evader's home region H."""
    d = default_separation(alpha, r) if d is None else d
    phi = alpha / 3.0 - math.asin(r / d)
    if phi <= 0:
        raise ValueError(f"separation d = {d:.4g} must exceed r / sin(alpha/3) = {r / math.sin(alpha / 3):.4g}")
    k = 1.0 + 1.0 / corollary_rate(alpha)
    return (d * k * math.cos(phi) + math.sqrt(d * d - r * r)) / (1.0 - math.cos(phi))


def evader_win_radius(alpha: float, r: float, d: float | None = None) -> float:
    """Theorem 11.1 (Eq 11.12): the three-phase evader never leaves this radius, so in
    any arena at least this large it is never captured."""
    d = default_separation(alpha, r) if d is None else d
    return home_radius(alpha, r, d) + d * (2.0 + 1.0 / corollary_rate(alpha))
