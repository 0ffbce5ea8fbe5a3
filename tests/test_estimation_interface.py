"""The uniform estimator interface and the factory (``make_estimator``)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from twin.estimation import ESTIMATOR_NAMES, BearingEstimator, bearing, make_estimator

SIG = math.radians(15.0)
PRIOR = dict(prior_mean=[0.0, 0.0], prior_cov=150.0**2 * np.eye(2))


class _Pose:  # stands in for twin.devices.Pose
    def __init__(self, x_m, y_m, heading_rad=0.0):
        self.x_m, self.y_m, self.heading_rad = x_m, y_m, heading_rad


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_every_estimator_has_the_interface_and_agrees(name):
    rng = np.random.default_rng(17)
    truth = np.array([40.0, 70.0])
    est = make_estimator(name, sigma_rad=SIG, **PRIOR)
    assert isinstance(est, BearingEstimator) and est.name == name
    ang = np.linspace(0, 2 * math.pi, 16, endpoint=False)
    S = truth + 120.0 * np.c_[np.cos(ang), np.sin(ang)]
    z = bearing(S, truth) + rng.normal(0, SIG, 16)
    for i, (zi, si) in enumerate(zip(z, S)):
        sensor = _Pose(*si) if i % 2 else tuple(si)  # pairs and Pose-like objects
        res = est.update(zi, sensor)
        assert res.accepted, res.reason
    assert est.ready
    x, C = est.estimate(), est.covariance()
    assert x.shape == (2,) and C.shape == (2, 2) and np.allclose(C, C.T)
    assert len(est.measurements) == 16 and est.rejected == []
    assert np.linalg.norm(x - truth) < 25.0
    # 16 bearings at 120 m, sigma 15 deg: std ~ 120 * 0.26 / sqrt(8) ~ 11 m per axis
    assert 5.0 < math.sqrt(C[0, 0]) < 20.0 and 5.0 < math.sqrt(C[1, 1]) < 20.0


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_not_ready_estimators_are_finite(name):
    est = make_estimator(name, sigma_rad=SIG)
    assert not est.ready
    assert np.all(np.isfinite(est.estimate())) and np.all(np.isfinite(est.covariance()))
    est.update(0.3, (1.0, 2.0))
    assert not est.ready and len(est.measurements) == 1
    assert np.all(np.isfinite(est.estimate())) and np.all(np.isfinite(est.covariance()))


def test_factory_errors():
    with pytest.raises(ValueError, match="unknown estimator"):
        make_estimator("particle")
    with pytest.raises(ValueError, match="ekf"):
        make_estimator("ekf", bogus=1)
    assert make_estimator(" EKF ", **PRIOR).name == "ekf"
    assert make_estimator("mhekf", max_hypotheses=8, **PRIOR).max_hypotheses == 8


def test_per_update_sigma_overrides_default():
    a = make_estimator("ekf", sigma_rad=SIG, **PRIOR)
    b = make_estimator("ekf", sigma_rad=0.05, **PRIOR)
    a.update(0.1, (-200.0, 0.0), sigma_rad=0.05)
    b.update(0.1, (-200.0, 0.0))
    assert np.allclose(a.covariance(), b.covariance())
    assert a.measurements[0].sigma_rad == 0.05


def test_estimation_package_imports_no_simpy_or_rerun():
    pkg = Path(__file__).resolve().parents[1] / "twin" / "estimation"
    for path in pkg.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            for n in names:
                root = n.split(".")[0]
                assert root in {"numpy", "scipy", "math", "dataclasses", "typing",
                                "__future__"}, f"{path.name} imports {n}"
