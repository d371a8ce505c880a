"""Closed-loop behaviour of every arm controller on the thesis scenarios (10 s runs)."""

from functools import lru_cache

import numpy as np
import pytest

from smc_control import config
from smc_control.analysis import metrics
from smc_control.controllers.arm_rbf_smc import ideal_output
from smc_control.loop import single
from smc_control.trajectories import ReferencePoint


@lru_cache(maxsize=None)
def run(controller, *overrides):
    cfg = config.build('arm', controller, overrides=dict(overrides))
    return single.simulate(cfg, duration=10.0)


def last_5s_rmse(result):
    window = result.time >= 5.0
    error = result.ref_position - result.position()
    return np.array([metrics.rmse(error[window, j], result.time[window]) for j in range(2)])


def chattering(result):
    window = result.time >= 5.0
    return np.array([metrics.total_variation_rate(result.effort[window, j], result.time[window])
                     for j in range(2)])


@pytest.mark.parametrize('switching', ['sign', 'saturation', 'tanh', 'super_twisting',
                                       'implicit', 'implicit_tde'])
def test_smc_tracks_sin_and_cos_on_point_mass_arm(switching):
    result = run('smc', ('smc.switching', switching))
    assert np.all(last_5s_rmse(result) < 5e-4)
    # the arm starts at rest at q = 0 while q2d(0) = 1: the transient is real
    assert np.abs(result.ref_position - result.position())[0, 1] == pytest.approx(1.0)


def test_boundary_layer_tanh_and_super_twisting_reduce_chattering():
    sign = chattering(run('smc', ('smc.switching', 'sign')))
    layer = chattering(run('smc', ('smc.switching', 'saturation')))
    smooth = chattering(run('smc', ('smc.switching', 'tanh')))
    twisting = chattering(run('smc', ('smc.switching', 'super_twisting')))
    assert np.all(sign > 100.0 * layer)
    assert np.all(smooth < 2.0 * layer) and np.all(twisting < 2.0 * layer)


def test_implicit_switching_removes_the_chattering_of_sampling_with_the_same_gain():
    # issue 26's goal on the thesis arm: 100x less chattering than sign, RMSE no worse
    sign = run('smc', ('smc.switching', 'sign'))
    implicit = run('smc', ('smc.switching', 'implicit'))
    assert np.all(chattering(sign) > 100.0 * chattering(implicit))
    assert np.all(last_5s_rmse(implicit) <= last_5s_rmse(sign))


def test_implicit_switching_lands_the_nominal_sliding_variable_on_the_surface():
    # Acary and Brogliato: with |s| <= h k the value cancels s over one period, else it is +-k
    from smc_control.controllers import switching
    h, k = 1e-3, np.array([5.0, 2.0])
    settings = (switching.IMPLICIT, h, None, None)
    inside = np.array([1e-3, -1.5e-3])
    assert np.allclose(inside - h * switching.term(settings, inside, k), 0.0, atol=1e-15)
    outside = np.array([0.1, -0.01])
    assert np.array_equal(switching.term(settings, outside, k), np.array([5.0, -2.0]))
    assert switching.term(settings, 0.3, 0.0) == 0.0  # k = 0: no term, no division by zero


def test_implicit_tde_cancels_what_else_moves_s_from_one_period_to_the_next():
    # s driven by an unknown d besides the term: ds/dt = d - T, held over each period h.
    # The implicit law leaves s about h d off the surface; with the time-delay estimate the
    # residue is h^2 dd/dt, and a constant d is cancelled exactly after the first periods
    from smc_control.controllers import switching
    h, k = 1e-3, np.array([12.0, 12.0])

    def residue(kind, disturbance, steps=3000):
        term, s, worst = switching.SwitchingTerm(h), np.array([0.5, -0.2]), np.zeros(2)
        params = {'switching': kind, 'boundary_layer': 0.05}
        for j in range(steps):
            value = switching.term(term.settings(params), s, k)
            term.advance(s, params, k)
            s = s + h * (disturbance(j * h) - value)
            if j * h > 1.0:  # after the reaching phase
                worst = np.maximum(worst, np.abs(s))
        return worst
    constant = lambda t: np.array([10.0, -4.0])  # noqa: E731
    assert np.all(residue('implicit', constant) == pytest.approx(h * np.array([10.0, 4.0])))
    assert np.all(residue('implicit_tde', constant) < 1e-12)
    sine = lambda t: 10.0 * np.sin(t) * np.ones(2)  # noqa: E731
    assert np.all(residue('implicit', sine) > 1e-3)  # h |d| at its peak
    assert np.all(residue('implicit_tde', sine) <= 1.01 * h ** 2 * 10.0)  # h^2 max |dd/dt|
    # a law changed at run time (a ROS parameter) forgets the memory: back on implicit_tde,
    # its first period is the implicit law's again
    term, s = switching.SwitchingTerm(h), np.array([1e-3, 2e-3])
    term.advance(s, {'switching': 'implicit_tde'}, k)
    assert term.memory is not None
    term.advance(s, {'switching': 'sign'}, k)
    assert term.memory is None
    assert term.settings({'switching': 'implicit_tde'})[0] == switching.IMPLICIT


def test_implicit_tde_tracks_the_disturbed_arm_far_closer_than_implicit_without_chattering():
    liu = (('plant.model', 'p_vector'), ('plant.friction', True), ('plant.disturbance', True))
    sign = run('smc', ('smc.switching', 'sign'), *liu)
    implicit = run('smc', ('smc.switching', 'implicit'), *liu)
    tde = run('smc', ('smc.switching', 'implicit_tde'), *liu)
    assert np.all(last_5s_rmse(tde) < last_5s_rmse(implicit) / 10.0)
    assert np.all(chattering(sign) > 100.0 * chattering(tde))


def test_smc_rejects_liu_friction_and_disturbance():
    result = run('smc', ('plant.model', 'p_vector'), ('plant.friction', True),
                 ('plant.disturbance', True))
    assert np.all(last_5s_rmse(result) < 5e-4)


def test_computed_torque_tracks():
    result = run('computed_torque')
    assert np.all(last_5s_rmse(result) < 1e-3)


@pytest.mark.parametrize('switching', ['sign', 'saturation', 'super_twisting'])
def test_backstepping_tracks(switching):
    result = run('backstepping', ('backstepping.switching', switching))
    assert np.all(last_5s_rmse(result) < 5e-4)


def test_rbf_smc_learns_on_liu_arm_with_friction_and_disturbance():
    learned = run('rbf_smc')
    frozen = run('rbf_smc', ('rbf_smc.adapt', False))
    plant = learned.config.plant
    assert plant['model'] == 'p_vector' and plant['friction'] and plant['disturbance']
    on, off = last_5s_rmse(learned), last_5s_rmse(frozen)
    assert np.all(on < 5e-3)
    assert np.all(off > 20.0 * on)
    # f_hat approaches the true f of thesis 3.60 (computed with the true plant)
    model = learned.config.system.build_model(plant)
    reference = ReferencePoint(learned.ref_position, learned.ref_velocity,
                               learned.ref_acceleration)
    lam = learned.config.build_controller().params['lambda']
    f_true = ideal_output(model, learned.state, reference, lam)
    f_hat = learned.internals[:, [learned.labels.index('f_hat1'),
                                  learned.labels.index('f_hat2')]]
    first, last = learned.time < 1.0, learned.time >= 5.0
    error_last = np.sqrt(np.mean((f_true[last] - f_hat[last]) ** 2, axis=0))
    error_first = np.sqrt(np.mean((f_true[first] - f_hat[first]) ** 2, axis=0))
    size = np.sqrt(np.mean(f_true[last] ** 2, axis=0))
    assert np.all(error_last < 0.05 * size)
    assert np.all(error_last < 0.1 * error_first)


def test_diagonal_centres_are_available_too():
    result = run('rbf_smc', ('rbf_smc.centres', 'diagonal'))
    assert np.all(np.isfinite(result.state))
    assert result.internals[-1, result.labels.index('w_norm')] > 0.0


def test_passive_arm_gets_zero_effort_and_does_not_track():
    result = run('none')
    assert np.all(result.effort == 0.0)
    assert np.all(last_5s_rmse(result) > 0.3)


def test_runs_are_bit_identical():
    cfg = config.build('arm', 'rbf_smc')
    first = single.simulate(cfg, duration=1.0)
    second = single.simulate(cfg, duration=1.0)
    assert np.array_equal(first.state, second.state)
    assert np.array_equal(first.internals, second.internals)


def test_runtime_gain_change_is_validated():
    controller = config.build('arm', 'smc').build_controller()
    controller.set_param('k', [2.0, 3.0])
    assert controller.params['k'] == (2.0, 3.0)
    with pytest.raises(ValueError, match='>= 0'):
        controller.set_param('k', [-1.0, 1.0])
    rbf = config.build('arm', 'rbf_smc').build_controller()
    with pytest.raises(ValueError, match='read-only'):
        rbf.set_param('n_nodes', 4)


@pytest.mark.parametrize('system, controller', [
    ('arm', 'rbf_smc'), ('pendulum', 'rbf_smc'), ('cartpole', 'rbf_smc')])
def test_out_of_the_loop_adaptation_pauses(system, controller):
    cfg = config.build(system, controller)
    shadow = cfg.build_controller()
    shadow.in_loop = False
    trajectory = cfg.trajectory()
    x = np.array(cfg.run['initial_state']) + 0.05
    networks = [getattr(shadow, name) for name in ('network', 'f_network', 'g_network')
                if hasattr(shadow, name)]
    before = [np.copy(network.weights) for network in networks]
    for k in range(200):
        shadow.update(k * cfg.dt, x, trajectory(k * cfg.dt))
    assert all(np.array_equal(a, n.weights) for a, n in zip(before, networks))
    shadow.in_loop = True
    shadow.update(0.2, x, trajectory(0.2))
    assert not any(np.array_equal(a, n.weights) for a, n in zip(before, networks))


def test_out_of_the_loop_super_twisting_integrator_holds():
    cfg = config.build('arm', 'smc', overrides={'smc.switching': 'super_twisting'})
    shadow = cfg.build_controller()
    shadow.in_loop = False
    reference = cfg.trajectory()(0.0)
    x = np.array([0.3, -0.2, 0.0, 0.0])
    for _ in range(100):
        shadow.update(0.0, x, reference)
    assert np.all(shadow.switch.integral == 0.0)
    shadow.in_loop = True
    shadow.update(0.0, x, reference)
    assert np.all(shadow.switch.integral != 0.0)


def test_efforts_beyond_the_limit_are_saturated_and_only_those():
    limited = run('smc', ('effort_limit', 60.0))
    command, effort = limited.command, limited.effort
    over = np.abs(command) > 60.0
    assert over.any() and (~over).any()
    assert np.array_equal(effort[over], np.sign(command[over]) * 60.0)
    assert np.array_equal(effort[~over], command[~over])
