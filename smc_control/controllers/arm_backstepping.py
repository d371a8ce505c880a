"""
Backstepping sliding mode control of the two-link arm, after thesis eqs. 4.14 to 4.23.

The pendulum design of chapter 4 carried over to the arm, one joint vector at
a time (e = q - q_d here, the sign of 4.14):

Step 1 (4.14 to 4.19).  With V1 = 1/2 e^T e, the virtual control
dq = dq_d - C1 e would give dV1 = -e^T C1 e.  Its mismatch is the sliding
variable s = de + C1 e (4.18), and dV1 = e^T s - e^T C1 e.

Step 2 (4.20 to 4.23).  With V2 = V1 + 1/2 s^T s and
ds = H^-1 (tau - C dq - G - F - tau_d) - ddq_d + C1 de, the control

    tau = H (ddq_d - C1 de - e - C2 s - eta sw(s)) + C dq + G

gives dV2 = -e^T C1 e - s^T C2 s - s^T eta sw(s) - s^T H^-1 (F + tau_d) <= 0
when eta_i bounds the i-th component of H^-1 (F + tau_d) (with sw = sgn).
The -e term, absent from a plain sliding mode law, cancels the cross term
e^T s of step 1.
"""

from . import switching
from .base import PerJoint, SlidingModeController
from ..parameters import gain


def law(q, dq, q_d, dq_d, ddq_d, g, switch):
    """
    Return (ddq_d - C1 de - e - C2 s - eta sw(s), s) with e = q - q_d and s = de + C1 e.

    Steps 1 and 2 above (4.14 to 4.22), elementwise like ``arm_smc.law``; g
    holds the values of ``ArmBackstepping.GAINS``.
    """
    e = q - q_d
    de = dq - dq_d
    s = de + g[0] * e
    return ddq_d - g[0] * de - e - g[1] * s - switching.term(switch, s, g[2]), s


class ArmBackstepping(PerJoint, SlidingModeController):
    """Two-step backstepping sliding mode control."""

    name = 'backstepping'
    GAINS = ('c1', 'c2', 'eta')
    STATIC = True
    SWITCH_GAIN = 'eta'
    PARAMS = (
        gain('c1', (5.0, 5.0), 'step-1 gain C1 per joint [1/s]',
             tune=(0.5, 50.0)),
        gain('c2', (5.0, 5.0), 'step-2 gain C2 per joint [1/s]',
             tune=(0.5, 50.0)),
        gain('eta', (1.0, 1.0), 'switching gain eta per joint [rad/s^2]',
             tune=(0.0, 20.0)),
    ) + switching.params(2)

    def update(self, t, x, reference):
        """Return the backstepping torque and the sliding variables."""
        q, dq = x[..., :self.n_joints], x[..., self.n_joints:]
        acc, s = self.apply_law(law, q, dq, reference)
        return self.model.inverse_dynamics(q, dq, acc), self.internals(s=s)
