"""
Sliding mode control of the two-link arm (thesis eqs. 3.41 to 3.54).

With e = q_d - q the sliding variable is (3.44 to 3.46)

    sigma = Lambda e + de,

and the control law, written with the nominal model (f = -H^-1 (C dq + G),
g = H^-1 of 3.34), is

    tau = H(q) (ddq_d + Lambda de + K sw(sigma)) + C(q, dq) dq + G(q),

which gives d(sigma)/dt = -K sw(sigma) on the nominal plant, hence
sigma^T d(sigma)/dt = -sum k_i |sigma_i| < 0 for sw = sgn (3.53 to 3.54).  The
thesis's 3.52 prints x_2d + lambda (x_1d - x_1) for the bracket; the derivative
of 3.44 gives ddq_d + Lambda de, used here.  Friction and disturbance are not
in the nominal model: K must exceed their effect on d(sigma)/dt.
"""

from . import switching
from .base import PerJoint, SlidingModeController
from ..parameters import gain


def sliding_variable(lam, e, de):
    """Return sigma = Lambda e + de (3.44 to 3.46), elementwise."""
    return lam * e + de


def acceleration(ref_acc, lam, de, switch):
    """Return the bracket ddq_d + Lambda de + K sw(sigma) of the control law, elementwise."""
    return ref_acc + lam * de + switch


class ArmSMC(PerJoint, SlidingModeController):
    """Model-based sliding mode control with a selectable switching function."""

    name = 'smc'
    PARAMS = (
        gain('lambda', (10.0, 10.0), 'sliding surface slope Lambda per joint [1/s]',
             tune=(1.0, 50.0)),
        gain('k', (5.0, 5.0), 'switching gain K per joint [rad/s^2]',
             tune=(0.1, 50.0)),
    ) + switching.params(2)

    def update(self, t, x, reference):
        """Return the torque of the control law above and the sliding variables."""
        q, dq = x[..., :self.n_joints], x[..., self.n_joints:]
        lam = self.gains('lambda')
        e = reference.position - q
        de = reference.velocity - dq
        sigma = sliding_variable(lam, e, de)
        switch = self.switching_term(sigma, self.gains('k'))
        acc = acceleration(reference.acceleration, lam, de, switch)
        tau = self.model.inverse_dynamics(q, dq, acc)
        return tau, self.internals(s=sigma)
