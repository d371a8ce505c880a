"""
RBF network adaptive sliding mode control of the two-link arm (thesis eqs. 3.56 to 3.80).

With e = q_d - q and s = de + Lambda e (3.58), the arm obeys
H ds = -C s - tau + f + tau_d (3.60), where

    f(x) = H (ddq_d + Lambda de) + C (dq_d + Lambda e) + G + F

is treated as unknown and learned by a Gaussian RBF network,
f_hat = W^T h(x), over x = [e, de, q_d, dq_d, ddq_d] (3.61, 3.69).  The control
and adaptive laws are

    tau = f_hat + Kv s - v,   v = -(eps_N + b_d) sw(s)        (3.72, 3.74)
    dW/dt = Gamma h s^T                                       (3.78)

and with L = 1/2 s^T H s + 1/2 tr(W~^T Gamma^-1 W~) they give
dL/dt = -s^T Kv s + s^T (eps + tau_d + v) <= 0 (3.79 to 3.80), using the
skew symmetry of dH/dt - 2C.  W is integrated with the control period (Euler).

Out of the loop (``in_loop`` false, on the ROS graph while another controller
drives the arm) law 3.78 is paused: it assumes this controller closes the loop,
and run on another controller's trajectory its s does not respond to its
output, so W would drift.  Switched back in, the controller resumes from the
weights it had learned.

Centres.  The thesis warns that with unsuitable Gaussian parameters "the RBF
network is unavailable" (section 3.5).  With ``centres: reference`` (default)
the n nodes sit at [0, 0, q_d(t_j), dq_d(t_j), ddq_d(t_j)] for n times t_j
evenly spread over one period of the run's reference, so they cover exactly the
inputs the reference visits; with ``centres: diagonal`` they sit at
c_j [1, ..., 1] for c_j evenly spaced in [-1, 1] (the layout of the thesis's
example), in normalized units.  Every input is divided by its range before the
Gaussian: ``error_scale`` for e, ``error_rate_scale`` for de, and the
reference's own amplitude for q_d, dq_d, ddq_d, so ``width`` is in units of
those ranges.
"""

import numpy as np

from . import switching
from .base import SlidingModeController
from .rbf_network import RBFNetwork, reference_centres
from ..parameters import gain, Param


def ideal_output(model, x: np.ndarray, reference, lam) -> np.ndarray:
    """
    Return f(x) of thesis 3.60 for the true plant ``model``: what f_hat approximates.

    f = H (ddq_d + Lambda de) + C (dq_d + Lambda e) + G + F, with e = q_d - q.
    Arrays may carry leading dimensions (e.g. one row per recorded sample).
    """
    q, dq = x[..., :2], x[..., 2:]
    lam = np.asarray(lam, dtype=float)
    e = reference.position - q
    de = reference.velocity - dq
    mass = np.einsum('...ij,...j->...i', model.mass_matrix(q), reference.acceleration + lam * de)
    coriolis = np.einsum('...ij,...j->...i', model.coriolis(q, dq), reference.velocity + lam * e)
    return mass + coriolis + model.gravity(q) + model.friction(dq)


class ArmRBFSMC(SlidingModeController):
    """Adaptive sliding mode control with an RBF estimate of the arm dynamics."""

    name = 'rbf_smc'
    PARAMS = (
        gain('lambda', (5.0, 5.0), 'sliding surface slope Lambda per joint [1/s]'),
        gain('kv', (50.0, 50.0), 'sliding variable feedback gain Kv per joint [N m s/rad]'),
        gain('eps_n', 0.2, 'bound eps_N of the network approximation error [N m]'),
        gain('b_d', 0.1, 'bound b_d of the disturbance [N m]'),
        gain('gamma', 100.0, 'adaptation gain Gamma'),
        Param('adapt', True, 'adapt the weights (false freezes them at their initial value)'),
        Param('centres', 'reference', 'centre layout: reference or diagonal',
              choices=('reference', 'diagonal'), read_only=True),
        Param('n_nodes', 16, 'number of hidden nodes', low=1, high=1000, read_only=True),
        gain('width', 0.8, 'Gaussian width in normalized input units', low=1e-6,
             read_only=True),
        gain('error_scale', 1.0, 'range of e used to normalize it [rad]', low=1e-9,
             read_only=True),
        gain('error_rate_scale', 5.0, 'range of de used to normalize it [rad/s]', low=1e-9,
             read_only=True),
        gain('initial_weight', 0.0, 'initial value of every weight', low=None,
             read_only=True),
    ) + switching.params(2)
    labels = ('s1', 's2', 'f_hat1', 'f_hat2', 'w_norm')

    def reset(self):
        """Place the centres and zero the weights."""
        super().reset()
        n = self.params['n_nodes']
        amplitude = [np.ones(2)] * 3
        if self.trajectory is not None:
            amplitude = [np.maximum(b, 1e-3) for b in self.trajectory.bounds()]
        self.scale = np.concatenate([np.full(2, self.params['error_scale']),
                                     np.full(2, self.params['error_rate_scale'])]
                                    + amplitude)
        if self.params['centres'] == 'reference' and self.trajectory is not None \
                and self.trajectory.kind == 'sine' and np.all(self.trajectory.omega > 0):
            period = 2.0 * np.pi / np.min(self.trajectory.omega)
            on_reference = reference_centres(self.trajectory, n, period)
            centres = np.hstack((np.zeros((n, 4)), on_reference)) / self.scale
        else:
            centres = np.outer(np.linspace(-1.0, 1.0, n), np.ones(10))
        self.network = RBFNetwork(centres, self.params['width'], 2,
                                  self.params['initial_weight'])
        self.network.reset()

    def network_input(self, x, reference):
        """Return the normalized network input [e, de, q_d, dq_d, ddq_d] (3.61)."""
        q, dq = x[..., :2], x[..., 2:]
        e = reference.position - q
        de = reference.velocity - dq
        ref = np.broadcast_to(np.concatenate((reference.position, reference.velocity,
                                              reference.acceleration)), e.shape[:-1] + (6,))
        return np.concatenate((e, de, ref), axis=-1) / self.scale, e, de

    def update(self, t, x, reference):
        """Return tau = f_hat + Kv s - v and adapt the weights."""
        z, e, de = self.network_input(x, reference)
        s = de + self.gains('lambda') * e
        h = self.network.features(z)
        f_hat = self.network.output(h)
        robust = self.switching_term(s, self.gains('eps_n') + self.gains('b_d'))
        tau = f_hat + self.gains('kv') * s + robust
        if self.params['adapt'] and self.in_loop:
            rate = self.gains('gamma')[..., None] * h[..., :, None] * s[..., None, :]
            self.network.adapt(self.dt * rate)
        return tau, {'s1': s[..., 0], 's2': s[..., 1], 'f_hat1': f_hat[..., 0],
                     'f_hat2': f_hat[..., 1], 'w_norm': self.network.weight_norm()}
