"""Liu's chap6_1 and chap9_7 examples as the ``reproduce`` scenarios set them up."""

import math

import numpy as np
import pytest
from smc_control.config import build
from smc_control.loop.single import simulate
from smc_control.studies.reproduce import SCENARIOS

BY_NAME = {s.name: s for s in SCENARIOS}


def scenario_config(name):
    scenario = BY_NAME[name]
    return build(scenario.system, scenario.controller, overrides=dict(scenario.overrides))


def test_chap9_7_law_is_liu_written_out():
    """One step of the scenario's controller against chap9_7ctrl.m, line by line."""
    config = scenario_config('liu_chap9_7')
    controller = config.build_controller()
    rng = np.random.default_rng(7)
    centres = 0.1 * np.array([-1.5, -1, -0.5, 0, 0.5, 1, 1.5])
    weights = np.full((2, 7), 0.1)  # W_f1, W_f2
    for t in rng.uniform(0, 10, 5):
        x = rng.normal(0, 0.2, 4)  # [q1, q2, dq1, dq2]
        q, dq = x[:2], x[2:]
        qd, dqd, ddqd = 0.1 * np.sin(t), 0.1 * np.cos(t), -0.1 * np.sin(t)
        e, de = qd - q, dqd - dq
        r = de + 5.0 * e
        h = np.array([[math.exp(-np.sum((np.array([e[i], de[i], qd, dqd, ddqd]) - c) ** 2)
                                / (10.0 * 10.0)) for c in centres] for i in range(2)])
        fn = np.sum(weights * h, axis=1)
        tol = fn + 20.0 * r + (0.2 + 0.1) * np.sign(r)  # tol = fn + Kv r - v
        effort, internals = controller.update(t, x, config.trajectory()(t))
        np.testing.assert_allclose(effort, tol, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose([internals['f_hat1'], internals['f_hat2']], fn, rtol=1e-12)
        weights = weights + config.dt * 15.0 * h * r[:, None]  # dW_i = 15 h_i r_i
        np.testing.assert_allclose(controller.network.weights.T, weights, rtol=1e-12)


def test_chap6_1_law_is_liu_written_out():
    """One step of the scenario's controller against chap6_1ctrl.m."""
    config = scenario_config('liu_chap6_1')
    controller = config.build_controller()
    g, mc, m, half = 9.8, 1.0, 0.1, 0.5
    rng = np.random.default_rng(3)
    for t in rng.uniform(0, 10, 5):
        x1, x2 = rng.normal(0, 0.1, 2)
        zd, dzd, ddzd = 0.1 * math.sin(math.pi * t), 0.1 * math.pi * math.cos(math.pi * t), \
            -0.1 * math.pi ** 2 * math.sin(math.pi * t)
        s = half * (4 / 3 - m * math.cos(x1) ** 2 / (mc + m))
        fx = (g * math.sin(x1) - m * half * x2 ** 2 * math.cos(x1) * math.sin(x1) / (mc + m)) / s
        gx = math.cos(x1) / (mc + m) / s
        z1, dz1 = x1 - zd, x2 - dzd
        z2 = x2 - (-35.0 * z1 + dzd)
        ut = (-fx - 10.1 * np.sign(z2) - 35.0 * dz1 + ddzd - 35.0 * z2 - z1) / (gx + 0.001)
        effort, _ = controller.update(t, np.array([x1, x2]), config.trajectory()(t))
        assert effort[0] == pytest.approx(ut, rel=1e-12, abs=1e-12)


def test_chap6_1_tracks_through_its_disturbance():
    config = scenario_config('liu_chap6_1')
    assert config.run['initial_state'] == (math.pi / 60, 0.0)
    result = simulate(config, duration=10.0)
    error = result.ref_position[:, 0] - result.position()[:, 0]
    after = result.time >= 1.0
    assert np.max(np.abs(error[after])) < 1e-3  # against a disturbance of 10 rad/s^2
    u = result.effort[:, 0]
    assert 15.0 < u.max() < 30.0 and -45.0 < u.min() < -25.0
    # the sign term of gain 10.1 / (g + 0.001) switches every few steps: chattering
    assert np.mean(np.abs(np.diff(u[after]))) > 1.0


def test_chap9_7_network_learns_and_tracks():
    config = scenario_config('liu_chap9_7')
    result = simulate(config, duration=10.0)
    error = np.abs(result.ref_position - result.position())
    early = (result.time >= 1.0) & (result.time < 3.0)
    late = result.time >= 8.0
    assert np.all(error[late].max(axis=0) < 0.5 * error[early].max(axis=0))
    assert np.all(error[late].max(axis=0) < 0.05)
    tau = result.effort
    # link 1 carries the gravity of both links (p4 + p5) g = 38 N m about the start
    assert 55.0 < tau[:, 0].max() < 80.0 and 12.0 < tau[:, 1].max() < 25.0
    assert np.all(np.abs(tau) < 100.0)


def test_per_joint_network_members_of_a_batch_equal_single_runs():
    from smc_control.loop.batch import member_config, simulate_batch
    config = scenario_config('liu_chap9_7')
    plants = [{}, {'friction_coeff': 0.1, 'disturbance_amplitude': 0.3}]
    gains = [{'gamma': 15.0}, {'gamma': 40.0, 'kv': (30.0, 10.0)}]
    batch = simulate_batch(config, plants=plants, gains=gains, duration=1.0, record=True)
    for k, (plant, gain) in enumerate(zip(plants, gains)):
        single = simulate(member_config(config, plant, gain), duration=1.0)
        assert np.abs(single.state - batch.state[:, k]).max() < 1e-12
