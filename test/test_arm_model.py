"""Physics of the two-link arm model, checked against first principles."""

import os

import numpy as np
import pytest
from ros_helpers import ROOT

from smc_control.loop.plant import PlantIntegrator
from smc_control.models.two_link_arm import LIU_P, point_mass_p, TwoLinkArm

ARMS = {'point_mass': TwoLinkArm(point_mass_p(1.0, 1.0, 1.0, 1.0)),
        'liu': TwoLinkArm(np.array(LIU_P))}
RNG = np.random.default_rng(7)
STATES = RNG.uniform(-3.0, 3.0, size=(20, 4))


@pytest.mark.parametrize('name', ARMS)
def test_mass_matrix_symmetric_positive_definite(name):
    arm = ARMS[name]
    for x in STATES:
        h = arm.mass_matrix(x[:2])
        assert np.allclose(h, h.T, atol=0.0)
        assert np.all(np.linalg.eigvalsh(h) > 0.0)


@pytest.mark.parametrize('name', ARMS)
def test_hdot_minus_2c_is_skew_symmetric(name):
    arm = ARMS[name]
    step = 1e-6
    for x in STATES:
        q, dq = x[:2], x[2:]
        h_dot = (arm.mass_matrix(q + step * dq) - arm.mass_matrix(q - step * dq)) / (2 * step)
        n = h_dot - 2.0 * arm.coriolis(q, dq)
        assert np.allclose(n + n.T, 0.0, atol=1e-7)
        assert np.abs(n).max() > 1e-3  # not trivially zero


def _lagrangian(q, dq, m1=1.0, m2=1.0, l1=1.0, l2=1.0, g=9.8):
    """L = T - U of two point masses from their Cartesian kinematics (angles from horizontal)."""
    y1 = l1 * np.sin(q[0])
    y2 = y1 + l2 * np.sin(q[0] + q[1])
    v1 = l1 * dq[0] * np.array([-np.sin(q[0]), np.cos(q[0])])
    v2 = v1 + l2 * (dq[0] + dq[1]) * np.array([-np.sin(q[0] + q[1]), np.cos(q[0] + q[1])])
    kinetic = 0.5 * m1 * v1 @ v1 + 0.5 * m2 * v2 @ v2
    return kinetic - g * (m1 * y1 + m2 * y2)


def _euler_lagrange_torque(q, dq, ddq):
    """Tau = d/dt dL/d(dq) - dL/dq by finite differences of the Cartesian Lagrangian."""
    h = 1e-4
    unit = np.eye(2)

    def dl_ddq(q, dq):
        return np.array([(_lagrangian(q, dq + h * u) - _lagrangian(q, dq - h * u)) / (2 * h)
                         for u in unit])

    dt = 1e-4
    ddt = (dl_ddq(q + dt * dq, dq + dt * ddq) - dl_ddq(q - dt * dq, dq - dt * ddq)) / (2 * dt)
    dl_dq = np.array([(_lagrangian(q + h * u, dq) - _lagrangian(q - h * u, dq)) / (2 * h)
                      for u in unit])
    return ddt - dl_dq


def test_point_mass_arm_obeys_lagrange_equations():
    arm = ARMS['point_mass']
    for x in STATES[:8]:
        ddq = RNG.uniform(-2, 2, size=2)
        expected = _euler_lagrange_torque(x[:2], x[2:], ddq)
        assert np.allclose(arm.inverse_dynamics(x[:2], x[2:], ddq), expected, atol=1e-5)


def test_hand_derived_state_matches_thesis_3_24_and_3_25():
    # q = (pi/2, 0), dq = (0, 0): the arm points straight up, no gravity torque;
    # ddq = (1, 0): tau1 = [(m1+m2) a1^2 + m2 a2^2 + 2 m2 a1 a2] = 2 + 1 + 2 = 5,
    # tau2 = m2 a2^2 + m2 a1 a2 = 2 (3.24, 3.25 with m = l = 1).
    arm = ARMS['point_mass']
    tau = arm.inverse_dynamics(np.array([np.pi / 2, 0.0]), np.zeros(2), np.array([1.0, 0.0]))
    assert np.allclose(tau, [5.0, 2.0], atol=1e-12)
    # q = (0, pi/2), dq = (1, 0), ddq = 0: tau1 = (m1+m2) g a1 = 19.6 (link 2 vertical),
    # tau2 = m2 a1 a2 dq1^2 sin(q2) = 1.
    tau = arm.inverse_dynamics(np.array([0.0, np.pi / 2]), np.array([1.0, 0.0]), np.zeros(2))
    assert np.allclose(tau, [19.6, 1.0], atol=1e-12)


def test_the_coriolis_term_of_3_30_is_the_derived_one_and_the_docs_list_every_correction():
    # the Lagrangian's velocity term in link 1's equation: -mu (2 dq1 dq2 + dq2^2) sin q2 with
    # mu = m2 a1 a2; the thesis prints sin theta1, no minus sign and theta1 for dtheta1
    arm = ARMS['point_mass']
    mu = arm.p[2]
    for x in STATES[:8]:
        q2, (dq1, dq2) = x[1], x[2:]
        gravity = arm.inverse_dynamics(x[:2], np.zeros(2), np.zeros(2))
        velocity = arm.inverse_dynamics(x[:2], x[2:], np.zeros(2)) - gravity
        assert velocity[0] == pytest.approx(-mu * (2 * dq1 * dq2 + dq2 ** 2) * np.sin(q2),
                                            abs=1e-12)
    text = open(os.path.join(ROOT, 'docs', 'REPRODUCTION.md')).read()
    entry = text.split('3.30 (')[1].split(', 3.82 (')[0]
    for part in ('-mu (2 dq1 dq2 + dq2^2) sin q2', 'theta1 for sin theta2', 'minus',
                 'dot on theta1'):
        assert part in ' '.join(entry.split()), part


def test_energy_conserved_without_input_friction_or_disturbance():
    for arm in ARMS.values():
        plant = PlantIntegrator(arm, 1e-3, 1, [0.3, -0.5, 1.0, -0.8], np.inf)
        e0 = arm.energy(plant.state)
        for _ in range(5000):
            plant.step(np.zeros(2))
        assert abs(arm.energy(plant.state) - e0) / abs(e0) < 1e-8
        assert np.abs(plant.state[2:]).max() > 0.5  # it really moved


def test_friction_and_disturbance_enter_as_in_3_81():
    arm = TwoLinkArm(np.array(LIU_P), friction_coeff=0.02, disturbance_amplitude=0.2)
    x = np.array([0.2, 0.4, 0.5, -0.3])
    tau = np.array([1.0, -2.0])
    t = 0.7
    ddq = arm.derivative(t, x, tau)[2:]
    residual = tau - arm.inverse_dynamics(x[:2], x[2:], ddq)
    assert np.allclose(residual, [0.02 + 0.2 * np.sin(t), -0.02 + 0.2 * np.sin(t)], atol=1e-12)


def test_batched_derivative_equals_single():
    arm = ARMS['liu']
    u = RNG.normal(size=(len(STATES), 2))
    batched = arm.derivative(0.3, STATES, u)
    single = np.array([arm.derivative(0.3, x, ui) for x, ui in zip(STATES, u)])
    assert np.array_equal(batched, single)


def test_non_physical_p_vector_rejected():
    with pytest.raises(ValueError, match='positive definite'):
        TwoLinkArm(np.array([1.0, 1.0, 2.0, 1.0, 1.0]))
