"""Physics of the reduced pendulum and the cart-pole, and how they relate."""

import numpy as np
import pytest

from smc_control.loop.plant import PlantIntegrator
from smc_control.models.cartpole import CartPole
from smc_control.models.pendulum import InvertedPendulum

RNG = np.random.default_rng(3)


def run_passive(model, x0, seconds, dt=1e-3):
    plant = PlantIntegrator(model, dt, 1, x0, np.inf)
    energy = [model.energy(plant.state)]
    for _ in range(int(seconds / dt)):
        plant.step(np.zeros(1))
        energy.append(model.energy(plant.state))
    return plant.state, np.array(energy)


def test_pendulum_energy_conserved_without_input():
    model = InvertedPendulum()
    state, energy = run_passive(model, [0.4, 0.0], 5.0)
    assert np.abs(energy - energy[0]).max() / abs(energy[0]) < 1e-8
    assert abs(state[0] - 0.4) > 0.5  # it fell


def test_cartpole_energy_conserved_without_input_or_friction():
    model = CartPole(b=0.0)
    state, energy = run_passive(model, [0.0, 0.3, 0.2, -0.1], 5.0)
    assert np.abs(energy - energy[0]).max() / abs(energy[0]) < 1e-8


def test_cart_friction_dissipates():
    model = CartPole(b=0.5)
    _, energy = run_passive(model, [0.0, 1.0, 0.0, 0.0], 3.0)
    assert energy[-1] < energy[0] - 1e-3


def test_reduced_pendulum_is_the_cartpole_without_cart_friction():
    # thesis 4.2 uses a uniform pole of half length l: I = m l^2 / 3 about its centre
    pendulum = InvertedPendulum(mc=1.0, m=0.1, l=0.5)
    cartpole = CartPole(M=1.0, m=0.1, l=0.5, I=0.1 * 0.5 ** 2 / 3.0, b=0.0)
    for angle, rate, force in RNG.uniform(-1.0, 1.0, size=(10, 3)):
        reduced = pendulum.derivative(0.0, np.array([angle, rate]), np.array([force]))[1]
        _, full = cartpole.accelerations(np.array([0.0, angle, 0.3, rate]), force)
        assert reduced == pytest.approx(full, rel=1e-12)


def test_positive_force_accelerates_cart_and_angle():
    cartpole = CartPole()
    ddx, ddphi = cartpole.accelerations(np.zeros(4), 1.0)
    assert ddx > 0 and ddphi > 0
    assert InvertedPendulum().input_gain(np.zeros(2)) > 0


def test_linear_model_matches_nonlinear_to_first_order():
    nonlinear, linear = CartPole(), CartPole(linear=True)
    direction = np.array([0.2, -0.5, 0.3, 0.7])
    force = 0.4
    for scale in (1e-2, 1e-3):
        x = scale * direction
        gap = nonlinear.derivative(0.0, x, np.array([scale * force])) \
            - linear.derivative(0.0, x, np.array([scale * force]))
        # the difference is second order: shrinking the state 10x shrinks it 100x or more
        assert np.abs(gap).max() < 10 * scale ** 2
    a_matrix, b_matrix = nonlinear.linear_matrices()
    x = 1e-6 * direction
    step = nonlinear.derivative(0.0, x, np.zeros(1)) / 1e-6
    assert np.allclose(a_matrix @ direction, step, atol=1e-5)
    assert a_matrix[3, 1] > 0  # upright is unstable: the sign slip of thesis 4.13 corrected
    assert b_matrix[2, 0] > 0
