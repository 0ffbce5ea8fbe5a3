"""Detection range from the whole radio chain (thesis ch 2, 8.1): a shallow tag is heard to
about 100 m (100-200 m seen), a deep one much less; ice and snow shorten it.

The range is measured, not computed: pulses from many tags (own shadowing and multipath
fields) at many places on circles of radius d, the loop pointed at the tag, through the
receiver; the range is where the detected fraction crosses 50%.
"""

import math

import numpy as np
import pytest

from twin.physics.antenna import LoopAntenna
from twin.physics.propagation import Propagation
from twin.physics.radio import TagRadio, detection_range_m, listen, pulse_power_dbm
from twin.physics.receiver import ReceiverModel

DISTANCES = np.geomspace(5.0, 400.0, 30)


def detected_fraction(propagation: Propagation, depth_m: float, n_tags: int = 24, n_places: int = 40,
                      seed: int = 0) -> np.ndarray:
    ant, rx = LoopAntenna(), ReceiverModel()
    rng = np.random.default_rng(seed)
    tags = [TagRadio.build(48.0 + 0.01 * i, 1000 + i, propagation) for i in range(n_tags)]
    frac = []
    for d in DISTANCES:
        hits = 0
        for tag in tags:
            phi = rng.uniform(-math.pi, math.pi, n_places)
            xy = np.stack([-d * np.cos(phi), -d * np.sin(phi)], axis=1)  # tag at the origin, bearing phi
            p = pulse_power_dbm(tag, (0.0, 0.0), depth_m, xy, phi, ant, propagation, rng)
            hits += int(rx.measure(p, rng)[1].sum())
        frac.append(hits / (n_tags * n_places))
    return np.array(frac)


def range_50(frac: np.ndarray) -> float:
    """First distance where the detected fraction falls below 0.5 (log-interpolated)."""
    i = int(np.argmax(frac < 0.5))
    assert i > 0 and frac[i - 1] >= 0.5, "detection never crosses 50% on the grid"
    f0, f1 = frac[i - 1], frac[i]
    w = (f0 - 0.5) / (f0 - f1)
    return float(np.exp(np.log(DISTANCES[i - 1]) + w * (np.log(DISTANCES[i]) - np.log(DISTANCES[i - 1]))))


@pytest.fixture(scope="module")
def ranges():
    open_water = Propagation()
    winter = Propagation(ice_m=0.4, snow_m=0.1)
    heavy = Propagation(ice_m=0.8, snow_m=0.4)
    return {
        "shallow": range_50(detected_fraction(open_water, 0.75)),
        "one_m": range_50(detected_fraction(open_water, 1.0)),
        "deep": range_50(detected_fraction(open_water, 4.5)),
        "winter": range_50(detected_fraction(winter, 0.75)),
        "heavy": range_50(detected_fraction(heavy, 0.75)),
    }


def test_shallow_tag_heard_to_about_100_m(ranges):
    assert 85.0 <= ranges["shallow"] <= 130.0
    assert 75.0 <= ranges["one_m"] <= ranges["shallow"]


def test_deep_tag_much_less(ranges):
    assert ranges["deep"] < 0.45 * ranges["shallow"]
    assert 15.0 <= ranges["deep"] <= 50.0


def test_ice_and_snow_shorten_the_range(ranges):
    assert ranges["winter"] < 0.92 * ranges["shallow"]
    assert ranges["heavy"] < 0.9 * ranges["winter"]


def test_measured_range_matches_the_link_budget(ranges):
    for key, prop, depth in (("shallow", Propagation(), 0.75), ("deep", Propagation(), 4.5),
                             ("winter", Propagation(ice_m=0.4, snow_m=0.1), 0.75)):
        assert ranges[key] == pytest.approx(detection_range_m(depth, prop), rel=0.15)


def test_conductive_water_shortens_the_range():
    fresh = detection_range_m(2.0, Propagation(conductivity_us_cm=200.0))
    hard = detection_range_m(2.0, Propagation(conductivity_us_cm=800.0))
    assert hard < 0.75 * fresh


def test_listen_out_of_range_hears_only_false_alarms():
    prop = Propagation()
    tag = TagRadio.build(48.5, 5, prop)
    rx = ReceiverModel(false_alarm_rate_hz=0.0)
    t, r = listen(48.5, 0.0, 60.0, [(tag, (0.0, 0.0), 1.0)], np.array([600.0, 0.0]), 0.0, LoopAntenna(),
                  prop, rx, np.random.default_rng(0))
    assert t.size == 0
    t, r = listen(48.5, 0.0, 60.0, [(tag, (0.0, 0.0), 1.0)], np.array([30.0, 0.0]), 0.0, LoopAntenna(),
                  prop, rx, np.random.default_rng(0))
    assert 55 <= t.size <= 67 and np.all(r > -119.0)  # ~66 pulses, a few missed
    t2, _ = listen(48.6, 0.0, 60.0, [(tag, (0.0, 0.0), 1.0)], np.array([30.0, 0.0]), 0.0, LoopAntenna(),
                   prop, rx, np.random.default_rng(0))
    assert t2.size == 0  # tuned elsewhere
