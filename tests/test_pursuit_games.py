"""The games of thesis chapters 10 and 11 (twin.pursuit), played turn by turn."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.pursuit import covering, lion_man, open_plane, pursuers, theory
from twin.pursuit.game import play

R_CAPTURE = math.sqrt(2.0)  # step = r / sqrt(2), the largest step Lemma 11.3 allows


@pytest.mark.parametrize("alpha", [math.pi / 12, math.pi / 4, math.pi / 2])
def test_eq_10_2_reconstruction_closes_eq_10_8(alpha):
    """rho = alpha - asin((1 - 1/T_alpha) sin alpha) puts e(T) at angle alpha from p*(T),
    distance eta d(0) (Eq 10.8/10.9); gamma = (eta - 1)/T_alpha (Eq 10.15, 10.11)."""
    t_a, d0 = theory.round_factor(alpha), 7.0
    rho = theory.departure_angle(alpha)
    e_T = np.array([d0 + t_a * d0 * math.cos(rho), t_a * d0 * math.sin(rho)])
    v = e_T - np.array([t_a * d0, 0.0])
    assert math.atan2(v[1], v[0]) == pytest.approx(alpha, abs=1e-12)
    assert np.hypot(*v) == pytest.approx(theory.growth_factor(alpha) * d0, rel=1e-12)
    assert (theory.growth_factor(alpha) - 1) / t_a == pytest.approx(theory.corollary_rate(alpha), rel=1e-12)
    assert 0 < rho < alpha


@pytest.mark.parametrize("alpha", [math.pi / 8, math.pi / 4, math.pi / 2])
@pytest.mark.parametrize("policy", pursuers.POLICY_NAMES)
def test_open_plane_separation_grows_at_least_at_corollary_1_rate(alpha, policy):
    ev = open_plane.RoundEvader(alpha)
    g = play(pursuers.make_policy(policy, alpha), ev, 600, alpha, evader_start=(2.0, 0.0))
    sep, gamma = g.separation, theory.corollary_rate(alpha)
    ends = ev.round_starts[1:]
    assert len(ends) >= 3
    for t in ends:  # Theorem 10.1 holds at the end of each round
        assert sep[t] - sep[0] >= gamma * t - 1e-9, (t, sep[t])
    assert ev.replans == 0  # the real pursuer followed the evader's simulation exactly
    assert g.clipped_offsets == 0 and g.max_offset <= alpha + 1e-9
    assert g.winner == "evader"


def test_open_plane_with_exact_bearings_the_bearing_pursuer_holds_the_separation():
    """The control: an evader fleeing straight with true bearings gains nothing."""
    alpha = math.pi / 4
    g = play(pursuers.BearingPursuer(), lion_man.FleeingEvader(alpha, bias=0.0), 300, alpha,
             evader_start=(2.0, 0.0))
    assert np.allclose(g.separation, 2.0)


@pytest.mark.parametrize("alpha", [math.pi / 4, math.pi / 6, math.pi / 8, math.pi / 12])
@pytest.mark.parametrize("r", [R_CAPTURE, 2.0])
def test_covering_pursuer_captures_below_theorem_11_3(alpha, r):
    R = theory.pursuer_win_radius(alpha, r)
    rng = np.random.default_rng(11)
    evaders = [lion_man.ThreePhaseEvader(alpha, r, R), lion_man.FleeingEvader(alpha, 1.0),
               lion_man.FleeingEvader(alpha, -1.0), lion_man.FleeingEvader(alpha, 0.0)]
    evaders += [lion_man.RandomEvader(alpha, rng) for _ in range(4)]
    for ev in evaders:
        g = lion_man.play_lion_man(R, alpha, r, ev, 500)
        assert g.winner == "pursuer", (type(ev).__name__, g.turns)
        for k in range(2, g.turns):  # coverage (Definition 4) after every move from the centre on
            p, e = g.pursuer[k], g.evader[k - 1]
            assert covering.covers(p, e, r) or np.hypot(*(p - e)) <= r, (type(ev).__name__, k)
        assert all(np.hypot(*g.pursuer.T) <= R + 1e-9)


def test_lemma_11_3_progress_every_move():
    alpha, r = math.pi / 6, 2.0
    R = theory.pursuer_win_radius(alpha, r)
    g = lion_man.play_lion_man(R, alpha, r, lion_man.FleeingEvader(alpha, 1.0), 500)
    rad2 = np.hypot(*g.pursuer.T) ** 2
    for k in range(1, g.turns):
        assert rad2[k + 1] >= min(rad2[k] + 1 - 1e-9, R * R - 1e-9)


@pytest.mark.parametrize("policy", pursuers.POLICY_NAMES)
def test_three_phase_evader_escapes_above_theorem_11_1(policy):
    alpha, r = math.pi / 2, R_CAPTURE  # Theorem 11.1's radius is ~708 steps here
    R = math.ceil(theory.evader_win_radius(alpha, r))
    ev = lion_man.ThreePhaseEvader(alpha, r, R)
    g = lion_man.play_lion_man(R, alpha, r, ev, 10 * R, pursuer=pursuers.make_policy(policy, alpha, R))
    assert g.winner == "evader" and g.turns == 10 * R
    assert ev.resets >= 10  # the three phases ran to the end again and again
    assert g.clipped_offsets == 0  # every deception was within alpha
    assert np.hypot(*g.evader.T).max() <= theory.evader_win_radius(alpha, r)  # Eq 11.12
    assert g.separation.min() > r


def test_the_same_pursuer_captures_a_truthful_evader_in_that_arena():
    """The control for the test above: without the three phases the man is caught."""
    alpha, r = math.pi / 2, R_CAPTURE
    R = math.ceil(theory.evader_win_radius(alpha, r))
    g = lion_man.play_lion_man(R, alpha, r, lion_man.FleeingEvader(alpha, 0.0), 10 * R,
                               pursuer=pursuers.make_policy("drift-corrected", alpha, R))
    assert g.winner == "pursuer"


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="alpha"):
        covering.CoveringPursuer(math.pi / 3, 2.0, 5.0)
    with pytest.raises(ValueError, match="capture radius"):
        covering.CoveringPursuer(math.pi / 6, 1.0, 5.0)
    with pytest.raises(ValueError, match="alpha"):
        theory.corollary_rate(0.0)
