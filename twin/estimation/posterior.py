"""The fix a controller reports: the consistent batch fix's bearings, their exact posterior.

``consistent_fix`` (Eq 3.13-3.14 with every mode of the ambiguous set, a chi-square test
of the residual, outliers re-solved away) decides which bearings belong to the fix and
whether it is consistent with them; ``grid_posterior`` of the prior and those kept
bearings (both halves of each, the sensor position error at each cell's range, the
compass error) gives the reported mean and covariance.  The batch MAP's Laplace
covariance understates a fix from a few nearby bearings; the posterior's moments do not.
Beta-cautious (``twin.missions.beta_cautious``) and multistep (``twin.missions.multistep``)
both report this.  Units: m, m^2, rad, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .consistent import ConsistentFix, consistent_fix
from .grid import GridPosterior, grid_posterior


@dataclass
class PosteriorFix:
    """The consistent fix (which bearings, consistent, resolved) and the posterior of its kept bearings."""

    consistent: ConsistentFix
    posterior: GridPosterior

    @property
    def mean_xy_m(self) -> np.ndarray:
        return self.posterior.mean_xy_m

    @property
    def cov_m2(self) -> np.ndarray:
        return self.posterior.cov_m2


def posterior_fix(z_rad, sensors_xy_m, sigma_rad, *, prior_mean, prior_cov, position_sigma_m=0.0, times_s=None,
                  position_tau_s: float | None = None, common_sigma_rad: float = 0.0, x0s=(), alpha: float = 0.01,
                  resolve_prob: float = 0.99, max_reject: int = 2) -> PosteriorFix:
    """``consistent_fix`` of the bearings ``z_rad`` (N,) from ``sensors_xy_m`` (N, 2) and the
    Gaussian prior, then ``grid_posterior`` of the prior and the bearings it kept (module
    docstring).  Arguments as in ``consistent_fix``; bearings are ambiguous {z, z + pi}."""
    z = np.asarray(z_rad, dtype=float).reshape(-1)
    S = np.asarray(sensors_xy_m, dtype=float).reshape(-1, 2)
    cf = consistent_fix(z, S, sigma_rad, prior_mean=prior_mean, prior_cov=prior_cov,
                        position_sigma_m=position_sigma_m, times_s=times_s, position_tau_s=position_tau_s,
                        common_sigma_rad=common_sigma_rad, x0s=x0s, alpha=alpha, resolve_prob=resolve_prob,
                        max_reject=max_reject)
    kept = np.array(cf.kept, dtype=int)
    post = grid_posterior(z[kept], S[kept], sigma_rad, prior_mean=prior_mean, prior_cov=prior_cov,
                          position_sigma_m=position_sigma_m, common_sigma_rad=common_sigma_rad)
    return PosteriorFix(cf, post)
