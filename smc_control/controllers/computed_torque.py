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


def outer_loop(ref_acc, kp, kd, e, de):
    """Return u = ddq_d + Kd de + Kp e, the PD outer loop (3.36 to 3.38), elementwise."""
    return ref_acc + kd * de + kp * e


def filtered_error(kp, kd, e, de):
    """Return s = de + (Kp / Kd) e, elementwise."""
    return de + kp / kd * e


class ComputedTorque(PerJoint, Controller):
    """Computed torque control with a PD outer loop."""

    name = 'computed_torque'
    PARAMS = (
        gain('kp', (64.0, 64.0), 'outer-loop proportional gain per joint [1/s^2]',
             tune=(1.0, 400.0)),
        gain('kd', (16.0, 16.0), 'outer-loop derivative gain per joint [1/s]', low=1e-9,
             tune=(1.0, 60.0)),
    )

    def update(self, t, x, reference):
        """Return the computed torque and the filtered errors."""
        q, dq = x[..., :self.n_joints], x[..., self.n_joints:]
        kp, kd = self.gains('kp'), self.gains('kd')
        e = reference.position - q
        de = reference.velocity - dq
        tau = self.model.inverse_dynamics(q, dq, outer_loop(reference.acceleration, kp, kd, e, de))
        return tau, self.internals(s=filtered_error(kp, kd, e, de))
