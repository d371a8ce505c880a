"""
Sliding mode control of the full cart-pole, and its RBF-compensated variant.

Design.  The cart-pole has one input and two outputs, so one sliding variable
must carry both: s = S z over the tracking error z = [x - x_r, phi - phi_r,
dx - dx_r, dphi - dphi_r] (a combined sliding surface).  S is placed with
Ackermann's formula for sliding surfaces (Ackermann and Utkin, 1998) on the
linearization (A, B) of thesis 4.12 to 4.13:

    S = e_4^T [B, AB, A^2 B, A^3 B]^-1 (A - p1 I)(A - p2 I)(A - p3 I),

which gives S B = 1 and makes the motion on s = 0 of the linear model have
exactly the eigenvalues p1, p2, p3 (``poles``, all negative).  With
[ddx, ddphi] = a(z) + beta(z) u from the controller's model (nonlinear or
linear, whichever is chosen as the plant), the reaching law ds = -k s - eta sw(s)
gives

    u = -(S [dz_kin, a - dd_ref] + k s + eta sw(s)) / (S [0, 0, beta]).

Stability.  V = 1/2 s^2 has dV = -k s^2 - eta |s| + s delta, where delta is
the model error in ds; eta > |delta| makes s reach zero in finite time, after
which the state obeys the stable sliding dynamics (exactly for the linear
plant, to first order near upright for the nonlinear one, where S beta -> S B
= 1 stays away from zero).  The guard ``min_input_gain`` keeps the division
finite far from upright.

RBF variant (``rbf_smc``).  An RBF network over the normalized error z
estimates the model error delta: u gains -delta_hat / (S beta), and with
V = 1/2 s^2 + 1/2 W~^T Gamma^-1 W~ the adaptive law dW/dt = Gamma h s
(the same gradient law as thesis 3.78) gives dV = -k s^2 - eta |s| + s eps, so
a smaller eta suffices, with less chattering.
"""

import itertools

import numpy as np

from . import switching
from .base import SlidingModeController
from .rbf_network import RBFNetwork
from ..parameters import gain, Param


def ackermann_surface(a_matrix: np.ndarray, b_matrix: np.ndarray, poles) -> np.ndarray:
    """Return the row S that puts the sliding dynamics of (A, B) at ``poles``."""
    n = a_matrix.shape[0]
    columns = [b_matrix[:, 0]]
    for _ in range(n - 1):
        columns.append(a_matrix @ columns[-1])
    controllability = np.column_stack(columns)
    last_row = np.linalg.solve(controllability.T, np.eye(n)[-1])
    polynomial = np.eye(n)
    for pole in poles:
        polynomial = polynomial @ (a_matrix - pole * np.eye(n))
    return last_row @ polynomial


class CartPoleSMC(SlidingModeController):
    """Combined sliding surface control of cart position and pole angle."""

    name = 'smc'
    PARAMS = (
        Param('poles', (-2.0, -3.0, -4.0), 'eigenvalues of the sliding dynamics [1/s]',
              high=-1e-6, length=3, read_only=True),
        gain('k', 5.0, 'reaching gain k [1/s]',
             tune=(0.1, 50.0)),
        gain('eta', 0.5, 'switching gain eta [m/s^2 equivalent of s]',
             tune=(0.0, 5.0)),
        gain('min_input_gain', 0.05, 'lower bound on |S beta| in the division', low=1e-9),
    ) + switching.params(1, alpha=2.0, beta=5.0)
    labels = ('s',)

    def reset(self):
        """Place the sliding surface on the model's linearization."""
        super().reset()
        a_matrix, b_matrix = self.model.linear_matrices()
        self.surface = ackermann_surface(a_matrix, b_matrix, self.params['poles'])

    def error(self, x, reference):
        """Return z = x - x_ref for x = [x, phi, dx, dphi]."""
        target = np.concatenate((reference.position, reference.velocity))
        return x - target

    def compensation(self, z, s):
        """Return the estimate of the model error in ds (zero without a network)."""
        return 0.0

    def update(self, t, x, reference):
        """Return the cart force of the reaching law and s."""
        z = self.error(x, reference)
        # s and every term of ds keep a trailing axis of one (batch gains are (B, 1))
        s = (z @ self.surface)[..., None]
        drift_x, drift_phi = self.model.accelerations(x, 0.0)
        unit_x, unit_phi = self.model.accelerations(x, 1.0)
        ds_drift = (self.surface[0] * z[..., 2] + self.surface[1] * z[..., 3]
                    + self.surface[2] * (drift_x - reference.acceleration[0])
                    + self.surface[3] * (drift_phi - reference.acceleration[1]))[..., None]
        input_gain = (self.surface[2] * (unit_x - drift_x)
                      + self.surface[3] * (unit_phi - drift_phi))[..., None]
        floor = self.gains('min_input_gain')
        input_gain = np.where(np.abs(input_gain) < floor,
                              np.where(input_gain < 0, -floor, floor), input_gain)
        switch = self.switching_term(s, self.gains('eta'))
        delta_hat = self.compensation(z, s)
        u = -(ds_drift + delta_hat + self.gains('k') * s + switch) / input_gain
        return u, self.internals(s[..., 0], delta_hat)

    def internals(self, s, delta_hat):
        """Return the internals dict."""
        return {'s': s}


class CartPoleRBFSMC(CartPoleSMC):
    """The combined-surface controller with an RBF estimate of the model error."""

    name = 'rbf_smc'
    PARAMS = CartPoleSMC.PARAMS + (
        gain('gamma', 20.0, 'adaptation gain Gamma',
             tune=(0.0, 200.0)),
        Param('adapt', True, 'adapt the weights'),
        Param('state_scale', (0.5, 0.2, 1.0, 1.0), 'range of each error used to normalize '
              'it [m, rad, m/s, rad/s]', low=1e-9, length=4, read_only=True),
        Param('nodes_per_input', 3, 'grid points per input (nodes = this^4)', low=1, high=7,
              read_only=True),
        gain('width', 1.0, 'Gaussian width in normalized units', low=1e-9, read_only=True),
    )
    labels = ('s', 'delta_hat', 'w_norm')

    def reset(self):
        """Place the surface and a grid of centres over the normalized error."""
        super().reset()
        axis = np.linspace(-1.0, 1.0, self.params['nodes_per_input'])
        grid = np.array(list(itertools.product(axis, repeat=4)))
        self.network = RBFNetwork(grid, self.params['width'], 1)
        self.network.reset()

    def compensation(self, z, s):
        """Return delta_hat = W^T h(z) and adapt W by dW/dt = Gamma h s."""
        h = self.network.features(z / np.asarray(self.params['state_scale']))
        delta_hat = self.network.output(h)
        if self.params['adapt'] and self.in_loop:
            self.network.adapt(self.dt * self.gains('gamma')[..., None] * h[..., None]
                               * s[..., None])
        return delta_hat

    def internals(self, s, delta_hat):
        """Return s, the model-error estimate and the weight norm."""
        return {'s': s, 'delta_hat': delta_hat[..., 0], 'w_norm': self.network.weight_norm()}
