"""Reference trajectories and their analytic derivatives."""

import math

import numpy as np

from smc_control.parameters import defaults
from smc_control.trajectories import ARM_PARAMS, Trajectory


def test_arm_default_is_sin_pi_t_and_cos_pi_t():
    trajectory = Trajectory(defaults(ARM_PARAMS))
    for t in (0.0, 0.3, 1.7):
        point = trajectory(t)
        assert np.allclose(point.position, [math.sin(math.pi * t), math.cos(math.pi * t)])


def test_derivatives_match_finite_differences():
    params = dict(defaults(ARM_PARAMS), amplitude=(0.5, 2.0), omega=(1.0, 3.0),
                  offset=(0.1, -0.2))
    trajectory = Trajectory(params)
    h = 1e-5
    for t in (0.2, 1.1):
        point = trajectory(t)
        vel = (trajectory(t + h).position - trajectory(t - h).position) / (2 * h)
        acc = (trajectory(t + h).velocity - trajectory(t - h).velocity) / (2 * h)
        assert np.allclose(point.velocity, vel, atol=1e-6)
        assert np.allclose(point.acceleration, acc, atol=1e-5)


def test_step():
    params = dict(defaults(ARM_PARAMS), kind='step', amplitude=(0.5, -1.0), step_time=1.0,
                  offset=(0.1, 0.0))
    trajectory = Trajectory(params)
    assert np.allclose(trajectory(0.5).position, [0.1, 0.0])
    assert np.allclose(trajectory(1.0).position, [0.6, -1.0])
    assert np.allclose(trajectory(2.0).velocity, 0.0)


def test_sampling_a_run_matches_evaluating_each_step():
    sine = dict(defaults(ARM_PARAMS), offset=(0.1, -0.2))
    step = dict(defaults(ARM_PARAMS), kind='step', step_time=0.5)
    times = np.arange(1000) * 1e-3
    for params in (sine, step):
        trajectory = Trajectory(params)
        sampled = trajectory.sample(times)
        for k in (0, 499, 500, 999):
            point = trajectory(times[k])
            for field in range(3):
                assert sampled[field].shape == (1000, 2)
                assert np.allclose(sampled[field][k], point[field], rtol=0, atol=1e-15)
    assert np.all(Trajectory(step).sample(times).position[:500] == 0.0)
