"""Metrics and response figures on signals whose answers are known in closed form."""

import math

import numpy as np
import pytest

from smc_control.analysis import metrics, response

T = np.linspace(0.0, 4.0, 400001)  # two periods of a 0.5 Hz sine, fine sampling
A, W = 0.7, math.pi


def test_sine_integrals():
    e = A * np.sin(W * T)
    assert metrics.rmse(e, T) == pytest.approx(A / math.sqrt(2), rel=1e-6)
    assert metrics.iae(e, T) == pytest.approx(4 * 2 * A / W, rel=1e-6)  # 4 half periods
    assert metrics.ise(e, T) == pytest.approx(A ** 2 * 4.0 / 2, rel=1e-6)
    # |sin| over whole periods is symmetric about T/2: ITAE = (T/2) IAE
    assert metrics.itae(e, T) == pytest.approx(2.0 * metrics.iae(e, T), rel=1e-6)
    assert metrics.max_abs(e) == pytest.approx(A, rel=1e-9)


def test_rmse_does_not_depend_on_sampling():
    coarse = np.linspace(0.0, 4.0, 4001)
    assert metrics.rmse(A * np.sin(W * coarse), coarse) == pytest.approx(A / math.sqrt(2),
                                                                         rel=1e-6)


def test_settling_and_steady_state_of_an_exponential():
    t = np.linspace(0.0, 10.0, 100001)
    e = np.exp(-t)
    assert metrics.settling_time(e, t, 0.01) == pytest.approx(math.log(100.0), abs=1e-3)
    assert metrics.settling_time(np.ones_like(t), t, 0.01) != metrics.settling_time(
        np.ones_like(t), t, 0.01)  # never settles: NaN
    tail = t >= 9.0
    assert metrics.steady_state_error(e, t) == pytest.approx(np.mean(e[tail]), rel=1e-9)


def test_chattering_index_and_high_frequency_share():
    t = np.arange(0.0, 2.0, 1e-3)
    u = np.sin(2 * math.pi * 2 * t) + 0.5 * np.sin(2 * math.pi * 200 * t)
    share = metrics.high_frequency_share(u, t, 50.0)
    assert share == pytest.approx(0.25 / 1.25, abs=0.01)
    slow = np.sin(2 * math.pi * 1.0 * t)
    # total variation of one full period of a unit sine is 4
    assert metrics.total_variation_rate(slow[:1001], t[:1001]) == pytest.approx(4.0, rel=1e-3)
    square = np.sign(np.sin(2 * math.pi * 100 * t))
    assert metrics.total_variation_rate(square, t) > 50 * metrics.total_variation_rate(slow, t)


def test_first_order_step_response():
    tau = 0.4
    t = np.linspace(0.0, 5.0, 500001)
    y = 1.0 - np.exp(-t / tau)
    figures = response.response_figures(t, y, 0.0, 1.0)
    assert figures['delay_time'] == pytest.approx(tau * math.log(2), abs=1e-4)
    assert figures['rise_time'] == pytest.approx(tau * math.log(9), abs=1e-4)
    assert figures['overshoot_pct'] == 0.0
    assert figures['settling_time'] == pytest.approx(tau * math.log(50), abs=1e-4)


def test_second_order_overshoot_and_peak_time():
    zeta, wn = 0.3, 4.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    t = np.linspace(0.0, 8.0, 800001)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2)
                                      * np.sin(wd * t))
    figures = response.response_figures(t, y, 0.0, 1.0)
    assert figures['overshoot_pct'] == pytest.approx(
        100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), abs=1e-3)
    assert figures['peak_time'] == pytest.approx(math.pi / wd, abs=1e-4)


def test_sine_reference_window_targets_the_first_peak():
    t = np.arange(0.0, 3.0, 1e-3)
    desired = np.sin(math.pi * t)
    initial, target, end = response.target_window(t, desired)
    assert initial == 0.0 and target == pytest.approx(1.0, abs=1e-5)
    assert t[end - 1] == pytest.approx(1.0, abs=2e-3)
    figures = response.response_figures(t[:end], desired[:end], initial, target)
    assert figures['overshoot_pct'] == pytest.approx(0.0, abs=1e-3)
    assert figures['peak_time'] == pytest.approx(0.5, abs=1e-3)
    assert figures['delay_time'] == pytest.approx(1 / 6, abs=1e-3)  # sin(pi t) = 0.5
    cosine = np.cos(math.pi * t)
    initial, target, end = response.target_window(t, cosine)
    assert (initial, target) == (1.0, pytest.approx(-1.0, abs=1e-5))


def test_a_figure_is_given_only_where_its_definition_holds():
    t = np.linspace(0.0, 2.0, 20001)
    rising = 1.0 - np.exp(-t)  # monotone: its largest value is the window's last
    figures = response.response_figures(t, rising, 0.0, 1.0)
    assert math.isnan(figures['peak_time']) and figures['overshoot_pct'] == 0.0
    assert 'no peak inside the window' in figures['undefined']['peak_time']
    past = response.response_figures(t, 2.0 * rising, 0.0, 1.0)  # past the target, rising
    assert math.isnan(past['overshoot_pct']) and 'still moving' in past['undefined'][
        'overshoot_pct']
    assert figures['delay_time'] == pytest.approx(math.log(2), abs=1e-3)  # still defined
    # a cosine falls to its first extremum: a trough, said so
    cosine = np.cos(math.pi * t)
    initial, target, end = response.target_window(t, cosine)
    falling = response.response_figures(t[:end], cosine[:end], initial, target)
    assert falling['extremum'] == 'trough'
    assert not set(response.STEP_FIGURES) & set(falling['undefined'])
    assert falling['peak_time'] == pytest.approx(1.0, abs=1e-3)
    # a signal that starts at rest under a reference that starts at 1 answers no step
    late = 1.0 - np.exp(-5 * t)
    off = response.response_figures(t[:end], late[:end], float(late[0]), target,
                                    reference_initial=initial)
    assert all(math.isnan(off[f]) for f in response.STEP_FIGURES)
    assert 'not where the reference starts (1)' in off['undefined']['overshoot_pct']
    on = response.response_figures(t[:end], cosine[:end], 1.0, target, reference_initial=1.0)
    assert not set(response.STEP_FIGURES) & set(on['undefined'])


def test_sinusoid_figures_recover_a_known_gain_and_lag():
    t = np.arange(0.0, 6.0, 1e-3)
    desired = 0.5 + np.sin(W * t)
    actual = 0.5 + 0.8 * np.sin(W * t - math.radians(12.0))  # behind by 12 degrees
    figures = response.sinusoid_figures(t, actual, desired, W)
    assert figures['amplitude_ratio'] == pytest.approx(0.8, abs=1e-9)
    assert figures['phase_lag_deg'] == pytest.approx(12.0, abs=1e-9)
    assert figures['rmse'] == pytest.approx(math.sqrt(np.mean((desired - actual) ** 2)))
    ahead = response.sinusoid_figures(t, np.sin(W * t + 0.1), np.sin(W * t), W)
    assert ahead['phase_lag_deg'] == pytest.approx(-math.degrees(0.1), abs=1e-9)
