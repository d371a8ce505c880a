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


def law(q, dq, q_d, dq_d, ddq_d, g, switch):
    """
    Return (ddq_d + Lambda de + K sw(sigma), sigma) with e = q_d - q (3.44 to 3.52).

    Elementwise: arrays of joints (and batch members) or one joint's floats;
    g holds the values of ``ArmSMC.GAINS``, ``switch`` the switching settings
    (``switching.term``).  The bracket is the acceleration the nominal
    inverse dynamics turn into torque.
    """
    e = q_d - q
    de = dq_d - dq
    sigma = g[0] * e + de
    return ddq_d + g[0] * de + switching.term(switch, sigma, g[1]), sigma


class ArmSMC(PerJoint, SlidingModeController):
    """Model-based sliding mode control with a selectable switching function."""

    name = 'smc'
    GAINS = ('lambda', 'k')
    STATIC = True
    SWITCH_GAIN = 'k'
    PARAMS = (
        gain('lambda', (10.0, 10.0), 'sliding surface slope Lambda per joint [1/s]',
             tune=(1.0, 50.0)),
        gain('k', (5.0, 5.0), 'switching gain K per joint [rad/s^2]',
             tune=(0.1, 50.0)),
    ) + switching.params(2)

    def update(self, t, x, reference):
        """Return the torque of the control law above and the sliding variables."""
        q, dq = x[..., :self.n_joints], x[..., self.n_joints:]
        acc, sigma = self.apply_law(law, q, dq, reference)
        return self.model.inverse_dynamics(q, dq, acc), self.internals(s=sigma)
