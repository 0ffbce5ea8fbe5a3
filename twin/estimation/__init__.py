"""Bearing-only target estimation (thesis chapter 3, sections 5.1 and 5.5).

Pure numpy/scipy.  Angles in radians, CCW from east; positions in local metres
(x east, y north).  See ``base`` for the uniform estimator interface.
"""

from .base import (
    DEFAULT_GATE_NIS,
    ESTIMATOR_NAMES,
    UNOBSERVED_VAR_M2,
    BearingEstimator,
    UpdateResult,
    make_estimator,
)
from .batch import BatchEstimator, BatchResult, solve_batch
from .consistent import ConsistentFix, Mode, consistent_fix
from .ekf import EKF, ekf_update
from .grid import GridPosterior, grid_posterior
from .posterior import PosteriorFix, posterior_fix
from .fisher import (
    EllipseAxes,
    confidence_scale,
    crlb,
    ellipse_area,
    ellipse_axes,
    fisher_information,
    fisher_information_polar,
    information_update,
    min_eig,
    min_eig_information,
    nees,
    nees_interval,
    two_bearing_uncertainty,
)
from .measurement import (
    DEFAULT_SIGMA_RAD,
    Bearing,
    ambiguous_pair,
    angle_diff,
    axial_diff,
    bearing,
    circular_mean,
    circular_resultant_length,
    compass_deg_to_math_rad,
    jacobian,
    math_rad_to_compass_deg,
    split_ambiguous,
    wrap_angle,
)
from .mhekf import GaussianSumFilter, Hypothesis, MultiHypothesisEKF

__all__ = [
    "DEFAULT_GATE_NIS", "DEFAULT_SIGMA_RAD", "ESTIMATOR_NAMES", "UNOBSERVED_VAR_M2",
    "Bearing", "BearingEstimator", "UpdateResult", "make_estimator",
    "BatchEstimator", "BatchResult", "solve_batch",
    "ConsistentFix", "Mode", "consistent_fix",
    "EKF", "ekf_update",
    "GridPosterior", "grid_posterior", "PosteriorFix", "posterior_fix",
    "GaussianSumFilter", "Hypothesis", "MultiHypothesisEKF",
    "EllipseAxes", "confidence_scale", "crlb", "ellipse_area", "ellipse_axes",
    "fisher_information", "fisher_information_polar", "information_update",
    "min_eig", "min_eig_information", "nees", "nees_interval", "two_bearing_uncertainty",
    "ambiguous_pair", "angle_diff", "axial_diff", "bearing", "circular_mean",
    "circular_resultant_length", "compass_deg_to_math_rad", "jacobian",
    "math_rad_to_compass_deg", "split_ambiguous", "wrap_angle",
]
