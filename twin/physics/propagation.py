"""Propagation from a submerged tag to the antenna: received power before antenna gain.

Thesis ch 2: the signal attenuates with the fish's depth, the water's conductivity, ice
and snow thickness (and humidity); tags are heard from about 100 m, much less when deep
(8.1: 100-200 m seen). The model, in dB, for a tag ``depth_m`` below the water surface
(under ice: below the underside of the ice) at horizontal distance ``d`` (m):

    P_rx = P_tx - path_loss(d) - water(depth, conductivity) - ice_snow(ice, snow)
           + shadowing(receiver position) + fading(pulse)

* ``path_loss_db``: dual-slope log-distance. Free space up to ``breakpoint_m`` (10 m),
  then ``exponent`` 4 (40 dB/decade): the plane-earth / lateral-wave regime of a VHF
  link hugging the water surface with a ~1 m antenna mast (Rappaport, Wireless
  Communications 4.6; King, Lateral electromagnetic waves). 49 MHz: wavelength 6.1 m;
  closer than ``min_distance_m`` (1 m, the near field) the loss is held constant.
* ``water_attenuation_db``: plane-wave absorption of lossy water over the depth,
  alpha = omega sqrt(mu eps / 2) [sqrt(1 + (sigma / omega eps)^2) - 1]^(1/2) Np/m
  (8.686 dB per Np), plus the water-air interface (normal-incidence Fresnel
  transmission). In the good-conductor limit sigma >> omega eps this is the skin-depth
  formula alpha = sqrt(pi f mu sigma); fresh lake water at 49 MHz is *not* there
  (300 uS/cm: sigma / omega eps = 0.14), where that formula overstates the loss 3.8
  times (21 vs 5.5 dB/m), so the general form is used.
* ``ice_snow_attenuation_db``: effective dB per metre of ice and of snow. Pure ice and
  dry snow are nearly lossless at 49 MHz (~0.01 dB/m); lake ice carries slush, white
  ice and meltwater, and snow its liquid water: the defaults (5 dB/m ice, 10 dB/m snow)
  are engineering assumptions that make a winter lake (0.4 m ice, 0.1 m snow) cost 3 dB,
  to be calibrated against field detection ranges. Not first-principles.
* shadowing: log-normal, ``shadowing_sigma_db`` 4 dB, spatially smooth
  (``ShadowingField``, correlation length 30 m) per tag, so repeated measurements from
  one spot share it; per-pulse fading: independent log-normal, ``fading_sigma_db``
  3.5 dB (engineering assumption: a 2 m boat pitching and rolling tilts the loop, the
  fish's tail turns the tag's whip, wind ruffles the surface the lateral wave runs on).

``DEFAULT_TX_POWER_DBM`` (EIRP, with the interface and antenna efficiency constants folded
in) is calibrated so that, with the receiver defaults (``twin.physics.receiver``) and the
antenna pointed at it, a tag 0.75 m deep in 300 uS/cm open water is heard on half its
pulses at 100 m; at 4.5 m depth that range falls to about 30 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .fields import GaussianFieldBank

C_MPS = 299_792_458.0
MU0 = 4e-7 * math.pi
EPS0 = 8.854_187_8128e-12
NP_TO_DB = 20.0 / math.log(10.0)  # 8.686 dB per neper

FREQUENCY_MHZ = 49.0  # middle of the 48-50 MHz tag band (thesis ch 2)
WATER_REL_PERMITTIVITY = 80.0  # fresh water at ~10 C
CONDUCTIVITY_US_CM = 300.0  # Minnesota hard-water lakes, ~200-500 uS/cm
ICE_DB_PER_M = 5.0  # effective, see module docstring (assumption)
SNOW_DB_PER_M = 10.0  # effective, wet snow (assumption)
EXPONENT = 4.0
BREAKPOINT_M = 10.0
SHADOWING_SIGMA_DB = 4.0
SHADOWING_CORR_M = 30.0
FADING_SIGMA_DB = 3.5
DEFAULT_TX_POWER_DBM = -45.0  # calibrated: see module docstring and tests/test_radio_range.py


def wavelength_m(frequency_mhz: float = FREQUENCY_MHZ) -> float:
    return C_MPS / (frequency_mhz * 1e6)


def free_space_loss_db(d_m, frequency_mhz: float = FREQUENCY_MHZ):
    """Friis free-space loss 20 log10(4 pi d / lambda), dB."""
    return 20.0 * np.log10(4.0 * math.pi * np.asarray(d_m, dtype=float) / wavelength_m(frequency_mhz))


def path_loss_db(d_m, frequency_mhz: float = FREQUENCY_MHZ, exponent: float = EXPONENT,
                 breakpoint_m: float = BREAKPOINT_M, min_distance_m: float = 1.0):
    """Dual-slope distance loss (dB) at horizontal distance ``d_m`` (m): free space to
    ``breakpoint_m``, then ``10 * exponent`` dB per decade. Scalar in, float out."""
    d = np.maximum(np.asarray(d_m, dtype=float), min_distance_m)
    bp = max(breakpoint_m, min_distance_m)
    near = 20.0 * np.log10(4.0 * math.pi * np.minimum(d, bp) / wavelength_m(frequency_mhz))
    out = near + 10.0 * exponent * np.log10(np.maximum(d, bp) / bp)
    return float(out) if out.ndim == 0 else out


def water_alpha_np_per_m(conductivity_us_cm: float = CONDUCTIVITY_US_CM,
                         frequency_mhz: float = FREQUENCY_MHZ,
                         rel_permittivity: float = WATER_REL_PERMITTIVITY) -> float:
    """Attenuation constant of a lossy dielectric (Np/m); 1 uS/cm = 1e-4 S/m."""
    sigma = conductivity_us_cm * 1e-4
    omega = 2.0 * math.pi * frequency_mhz * 1e6
    eps = rel_permittivity * EPS0
    loss_tangent = sigma / (omega * eps)
    return omega * math.sqrt(MU0 * eps / 2.0) * math.sqrt(math.sqrt(1.0 + loss_tangent**2) - 1.0)


def interface_loss_db(conductivity_us_cm: float = CONDUCTIVITY_US_CM, frequency_mhz: float = FREQUENCY_MHZ,
                      rel_permittivity: float = WATER_REL_PERMITTIVITY) -> float:
    """Water-to-air power transmission loss at normal incidence, -10 log10(1 - |Gamma|^2), dB."""
    sigma = conductivity_us_cm * 1e-4
    omega = 2.0 * math.pi * frequency_mhz * 1e6
    n_water = complex(rel_permittivity, -sigma / (omega * EPS0)) ** 0.5
    gamma = (n_water - 1.0) / (n_water + 1.0)
    return -10.0 * math.log10(1.0 - abs(gamma) ** 2)


def water_attenuation_db(depth_m, conductivity_us_cm: float = CONDUCTIVITY_US_CM,
                         frequency_mhz: float = FREQUENCY_MHZ,
                         rel_permittivity: float = WATER_REL_PERMITTIVITY):
    """Loss (dB) of ``depth_m`` (m) of water above the tag plus the water-air interface."""
    alpha = water_alpha_np_per_m(conductivity_us_cm, frequency_mhz, rel_permittivity)
    loss = NP_TO_DB * alpha * np.maximum(np.asarray(depth_m, dtype=float), 0.0)
    loss = loss + interface_loss_db(conductivity_us_cm, frequency_mhz, rel_permittivity)
    return float(loss) if loss.ndim == 0 else loss


def ice_snow_attenuation_db(ice_m: float, snow_m: float, ice_db_per_m: float = ICE_DB_PER_M,
                            snow_db_per_m: float = SNOW_DB_PER_M) -> float:
    """Effective loss (dB) of the ice and snow cover (assumed coefficients, see module)."""
    return ice_db_per_m * max(ice_m, 0.0) + snow_db_per_m * max(snow_m, 0.0)


@dataclass(frozen=True)
class Propagation:
    """The lake's propagation parameters; ``loss_db`` is everything but shadowing and fading."""

    ice_m: float = 0.0
    snow_m: float = 0.0
    conductivity_us_cm: float = CONDUCTIVITY_US_CM
    frequency_mhz: float = FREQUENCY_MHZ
    exponent: float = EXPONENT
    breakpoint_m: float = BREAKPOINT_M
    ice_db_per_m: float = ICE_DB_PER_M
    snow_db_per_m: float = SNOW_DB_PER_M
    shadowing_sigma_db: float = SHADOWING_SIGMA_DB
    shadowing_corr_m: float = SHADOWING_CORR_M
    fading_sigma_db: float = FADING_SIGMA_DB

    def __post_init__(self) -> None:
        object.__setattr__(self, "_cover", {})
        bp = max(self.breakpoint_m, 1.0)
        object.__setattr__(self, "_fspl_bp", 20.0 * math.log10(4.0 * math.pi * bp / wavelength_m(self.frequency_mhz)))

    def cover_db(self, depth_m: float) -> float:
        """Distance-independent loss (dB): water column, interface, ice and snow."""
        c = self._cover.get(depth_m)
        if c is None:
            c = (water_attenuation_db(depth_m, self.conductivity_us_cm, self.frequency_mhz)
                 + ice_snow_attenuation_db(self.ice_m, self.snow_m, self.ice_db_per_m, self.snow_db_per_m))
            if len(self._cover) < 4096:
                self._cover[depth_m] = c
        return c

    def loss_db(self, d_m, depth_m: float):
        """Median loss (dB) at horizontal distance ``d_m`` (m, scalar or array) from a tag
        ``depth_m`` deep."""
        if isinstance(d_m, float):  # the common case, in plain floats
            bp = max(self.breakpoint_m, 1.0)
            d = max(d_m, 1.0)
            if d >= bp:
                pl = self._fspl_bp + 10.0 * self.exponent * math.log10(d / bp)
            else:
                pl = self._fspl_bp + 20.0 * math.log10(d / bp)
            return pl + self.cover_db(depth_m)
        return path_loss_db(d_m, self.frequency_mhz, self.exponent, self.breakpoint_m) + self.cover_db(depth_m)

    def range_for_loss_m(self, max_loss_db: float, depth_m: float) -> float:
        """Distance (m) at which ``loss_db`` reaches ``max_loss_db``: the median range for a
        link budget (inverse of the dual-slope law)."""
        budget = max_loss_db - self.cover_db(depth_m)
        at_bp = path_loss_db(self.breakpoint_m, self.frequency_mhz, self.exponent, self.breakpoint_m)
        if budget >= at_bp:
            return self.breakpoint_m * 10.0 ** ((budget - at_bp) / (10.0 * self.exponent))
        return max(wavelength_m(self.frequency_mhz) / (4.0 * math.pi) * 10.0 ** (budget / 20.0), 0.0)


class ShadowingField:
    """Log-normal shadowing (dB) of one tag's signal as a smooth function of the receiver
    position: zero mean, ``sigma_db`` std, Gaussian correlation of length ``corr_length_m``."""

    def __init__(self, sigma_db: float = SHADOWING_SIGMA_DB, corr_length_m: float = SHADOWING_CORR_M,
                 seed=0) -> None:
        self.sigma_db = float(sigma_db)
        self._field = GaussianFieldBank(1, corr_length_m, seed)

    def at(self, x_m: float, y_m: float) -> float:
        return float(self._field.at(x_m, y_m)[0]) * self.sigma_db

    def at_many(self, xy_m) -> np.ndarray:
        return self._field.at_many(xy_m)[:, 0] * self.sigma_db


def fading_db(rng: np.random.Generator, n: int, sigma_db: float = FADING_SIGMA_DB) -> np.ndarray:
    """Independent per-pulse log-normal fading, dB (n draws)."""
    if sigma_db <= 0:
        return np.zeros(n)
    return rng.normal(0.0, sigma_db, n)
