"""
Feedback linearization (computed torque) of the two-link arm (thesis eqs. 3.33 to 3.38).

The inner loop cancels the nominal dynamics, tau = g^-1 (-f + u) (3.35), which
leaves the double integrator ddq = u (3.36 to 3.38); the outer loop is PD
tracking, u = ddq_d + Kd de + Kp e with e = q_d - q, so the error obeys
dde + Kd de + Kp e = 0 on the nominal plant.  As a filtered error the
internals report s = de + (Kp / Kd) e per joint.
"""

from .base import Controller, PerJoint
from ..parameters import gain


def law(q, dq, q_d, dq_d, ddq_d, g, switch):
    """
    Return (ddq_d + Kd de + Kp e, de + (Kp / Kd) e) with e = q_d - q (3.36 to 3.38).

    Elementwise like ``arm_smc.law``; g holds the values of ``ComputedTorque.GAINS`` and
    ``switch`` is unused (no switching term).
    """
    e = q_d - q
    de = dq_d - dq
    return ddq_d + g[1] * de + g[0] * e, de + g[0] / g[1] * e


class ComputedTorque(PerJoint, Controller):
    """Computed torque control with a PD outer loop."""

    name = 'computed_torque'
    GAINS = ('kp', 'kd')
    STATIC = True
    PARAMS = (
        gain('kp', (64.0, 64.0), 'outer-loop proportional gain per joint [1/s^2]',
             tune=(1.0, 400.0)),
        gain('kd', (16.0, 16.0), 'outer-loop derivative gain per joint [1/s]', low=1e-9,
             tune=(1.0, 60.0)),
    )

    def update(self, t, x, reference):
        """Return the computed torque and the filtered errors."""
        q, dq = x[..., :self.n_joints], x[..., self.n_joints:]
        acc, s = self.apply_law(law, q, dq, reference)
        return self.model.inverse_dynamics(q, dq, acc), self.internals(s=s)
