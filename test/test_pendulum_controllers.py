"""Closed-loop behaviour of the pendulum and cart-pole controllers (thesis ch. 4, 5.2)."""

from functools import lru_cache

import numpy as np
import pytest

from smc_control import config
from smc_control.analysis import metrics
from smc_control.loop import single


@lru_cache(maxsize=None)
def run(system, controller, *overrides, duration=10.0):
    cfg = config.build(system, controller, overrides=dict(overrides))
    return single.simulate(cfg, duration=duration)


def error(result, joint=0):
    return result.ref_position[:, joint] - result.position()[:, joint]


def test_pendulum_smc_thesis_scenario():
    result = run('pendulum', 'smc')
    assert result.config.run['initial_state'] == pytest.approx((-np.pi / 60, 0.0))
    assert result.ref_position[250, 0] == pytest.approx(0.1 * np.sin(np.pi * 0.25))
    e = error(result)
    assert metrics.settling_time(e, result.time, 1e-3) < 0.5
    last = result.time >= 5.0
    assert metrics.rmse(e[last], result.time[last]) < 1e-5
    u = result.effort[:, 0]
    assert 10.0 < u.max() < 50.0 and u.min() > -10.0


def test_pendulum_smc_rejects_a_bounded_disturbance():
    result = run('pendulum', 'smc', ('plant.disturbance', True))
    last = result.time >= 5.0
    assert metrics.rmse(error(result)[last], result.time[last]) < 1e-4


def test_pendulum_smc_boundary_layer_removes_chattering():
    sign = run('pendulum', 'smc')
    layer = run('pendulum', 'smc', ('smc.switching', 'saturation'))
    last = sign.time >= 5.0
    assert metrics.total_variation_rate(sign.effort[last, 0], sign.time[last]) > \
        20 * metrics.total_variation_rate(layer.effort[last, 0], layer.time[last])


def test_pendulum_rbf_backstepping_thesis_scenario():
    result = run('pendulum', 'rbf_smc')
    assert result.config.run['initial_state'] == pytest.approx((np.pi / 60, 0.0))
    assert result.config.reference['omega'] == (1.0,)
    e = error(result)
    assert metrics.settling_time(e, result.time, 1e-3) < 0.5
    last = result.time >= 5.0
    assert metrics.rmse(e[last], result.time[last]) < 1e-4
    u = result.effort[:, 0]
    assert -100.0 < u.min() and u.max() < 50.0


def test_pendulum_rbf_guard_keeps_g_hat_positive_and_learns_f_plus_g_u():
    result = run('pendulum', 'rbf_smc')
    model = result.config.system.build_model(result.config.plant)
    f, g = model.drift(result.state), model.input_gain(result.state)
    f_hat = result.internals[:, result.labels.index('f_hat')]
    g_hat = result.internals[:, result.labels.index('g_hat')]
    u = result.effort[:, 0]
    g_min = result.config.build_controller().params['g_min']
    assert np.all(g_hat >= g_min - 1e-9)
    last, first = result.time >= 5.0, result.time < 0.05
    # what the tracking needs: the modelled acceleration f_hat + g_hat u approaches f + g u
    gap_last = np.sqrt(np.mean((f + g * u - f_hat - g_hat * u)[last] ** 2))
    gap_first = np.sqrt(np.mean((f + g * u - f_hat - g_hat * u)[first] ** 2))
    assert gap_last < 0.05 * gap_first
    # f_hat itself comes within 40 % (RMS) of f; see the module docstring on identifiability
    assert np.sqrt(np.mean((f - f_hat)[last] ** 2)) < 0.4 * np.sqrt(np.mean(f[last] ** 2))


def test_pendulum_rbf_run_cannot_tell_f_from_g():
    # what near-constant features can represent: the best constant pair (f_hat, g_hat)
    # explains f + g u almost exactly with a g_hat far from g (docs/REPRODUCTION.md)
    result = run('pendulum', 'rbf_smc')
    model = result.config.system.build_model(result.config.plant)
    last = result.time >= 5.0
    x, u = result.state[last], result.effort[last, 0]
    needed = model.drift(x) + model.input_gain(x) * u
    basis = np.column_stack((np.ones_like(u), u))
    (f_const, g_const), *_ = np.linalg.lstsq(basis, needed, rcond=None)
    residual = needed - basis @ (f_const, g_const)
    assert np.sqrt(np.mean(residual ** 2)) < 0.02 * np.sqrt(np.mean(needed ** 2))
    assert g_const < 0.2 * model.input_gain(x).mean()


@pytest.mark.parametrize('linear', [False, True])
@pytest.mark.parametrize('controller', ['smc', 'rbf_smc'])
def test_cartpole_reaches_the_cart_reference_with_the_pole_upright(controller, linear):
    result = run('cartpole', controller, ('plant.linear', linear))
    assert result.config.build_controller().model.linear is linear
    position, velocity = result.position(), result.velocity()
    assert np.abs(position[:, 1]).max() < 0.2  # the pole stays within 0.2 rad
    step = result.config.reference['amplitude'][0]
    assert step == 0.5
    assert metrics.settling_time(position[:, 0] - step, result.time, 0.02 * step) < 4.0
    assert metrics.settling_time(velocity[:, 0], result.time, 0.01) < 4.0
    assert abs(position[-1, 0] - step) < 1e-3


def test_cartpole_rbf_compensates_a_disturbance_smc_cannot():
    plain = run('cartpole', 'smc', ('plant.disturbance', True))
    compensated = run('cartpole', 'rbf_smc', ('plant.disturbance', True))
    last = plain.time >= 5.0

    def rms(result):
        return metrics.rmse(result.ref_position[last, 0] - result.position()[last, 0],
                            result.time[last])
    assert rms(compensated) < 0.2 * rms(plain)
    assert rms(compensated) < 5e-3


def test_nonlinear_and_linear_cartpole_agree_near_upright():
    nonlinear = run('cartpole', 'smc', ('plant.linear', False))
    linear = run('cartpole', 'smc', ('plant.linear', True))
    assert np.abs(nonlinear.state - linear.state).max() < 5e-3
    assert np.abs(nonlinear.state - linear.state).max() > 0.0
