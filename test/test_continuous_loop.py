"""The continuous loop: the law evaluated at every RK4 stage, the limit of the sampled loop."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from smc_control import config
from smc_control.loop import single


def closed_loop_ode(cfg):
    """Return the closed loop as one ODE, the law inside it (as Liu's ode45 examples run)."""
    model = cfg.system.build_model(cfg.simulated_plant())
    controller = cfg.build_controller()
    trajectory = cfg.trajectory()
    limit = cfg.run['effort_limit']

    def rate(t, x):
        u, _ = controller.update(t, x, trajectory(t))
        return model.derivative(t, x, np.clip(u, -limit, limit))
    return rate


@pytest.mark.parametrize('system, controller, overrides', [
    # smooth closed loops (tanh, a wide layer), where RK4 keeps its order
    ('pendulum', 'smc', {'smc.switching': 'tanh', 'smc.boundary_layer': 0.5,
                         'plant.disturbance': True}),
    ('arm', 'smc', {'smc.switching': 'tanh', 'smc.boundary_layer': 0.5, 'effort_limit': 1e4,
                    'rate': 100.0}),
])
def test_the_continuous_loop_is_rk4_on_the_closed_loop_ode(system, controller, overrides):
    errors = {}
    for substeps in (2, 4):
        cfg = config.build(system, controller, overrides=dict(overrides, substeps=substeps))
        continuous = single.simulate(cfg, duration=1.0, continuous=True)
        solved = solve_ivp(closed_loop_ode(cfg), (0.0, continuous.time[-1]),
                           np.array(cfg.run['initial_state'], dtype=float), method='DOP853',
                           t_eval=continuous.time, rtol=1e-12, atol=1e-13)
        errors[substeps] = np.max(np.abs(continuous.state - solved.y.T))
    sampled_error = np.max(np.abs(single.simulate(cfg, duration=1.0).state - solved.y.T))
    # fourth order: half the step, a sixteenth of the error (a law or reference taken at
    # the wrong instant of a stage would leave first or second order)
    assert errors[2] / errors[4] > 10
    assert sampled_error > 1e3 * errors[4]  # the held law is O(dt) off the ODE


def test_the_continuous_loop_removes_most_of_sign_chattering_on_chap6_1():
    from smc_control.analysis import metrics
    from smc_control.studies.reproduce import LIU_CHAP6_1
    cfg = config.build('pendulum', 'smc', overrides=dict(LIU_CHAP6_1.overrides, substeps=10))
    runs = [single.simulate(cfg, duration=2.0, continuous=continuous)
            for continuous in (False, True)]
    after = runs[0].time >= 1.0
    errors = [np.max(np.abs(r.ref_position[after, 0] - r.state[after, 0])) for r in runs]
    chattering = [metrics.total_variation_rate(r.effort[after, 0], r.time[after]) for r in runs]
    # the sampled sign law is held off the surface by about dt times the disturbance
    assert errors[1] < errors[0] / 10 and chattering[1] < chattering[0] / 5


@pytest.mark.parametrize('system, controller, overrides, kept', [
    ('arm', 'rbf_smc', {}, 'rbf_smc with switching sign'),
    ('arm', 'smc', {'smc.switching': 'super_twisting'}, 'switching super_twisting'),
    ('pendulum', 'smc', {'smc.switching': 'implicit'}, 'switching implicit'),
    ('pendulum', 'rbf_smc', {}, 'rbf_smc with switching none'),
])
def test_a_law_with_a_state_is_refused_in_one_line(system, controller, overrides, kept):
    cfg = config.build(system, controller, overrides=overrides)
    with pytest.raises(ValueError, match='keeps a state between periods') as error:
        single.simulate(cfg, duration=0.1, continuous=True)
    assert kept in str(error.value) and '\n' not in str(error.value)
