"""
RBF adaptive backstepping control of the inverted pendulum (thesis eqs. 4.24 to 4.47).

Step 1: e1 = x1 - x1d and the virtual control x2d = dx1d - k1 e1 (4.26 to 4.29;
the thesis prints e1 = dx1/dt - dx1d/dt in 4.26, where the derivation from 4.27
on uses e1 = x1 - x1d, and x1d for dx1d in 4.29).  Step 2: e2 = x2 - x2d (4.30) and

    u = (-e1 - f_hat + dx2d - k2 e2) / g_hat                   (4.34)

with dx2d = ddx1d - k1 de1 (the thesis prints the derivative of f_hat for f_hat).
This gives dV2 = -k1 e1^2 - k2 e2^2 + e2 (f - f_hat) + e2 (g - g_hat) u (4.35).
Two Gaussian networks over [x1, x2] estimate f = W1^T h and g = W2^T h
(4.36 to 4.39), adapted by the sigma-modified law 4.42 written per network:

    dW1/dt = Gamma1 (h e2 - n ||xi|| W1),
    dW2/dt = Gamma2 (h e2 u - n ||xi|| W2),     xi = [e1, e2].

Thesis values: Gamma1 = 500, Gamma2 = 0.5, n = 0.1, k1 = k2 = 35, five
centres [-0.5, -0.25, 0, 0.25, 0.5] (per input), width 15, initial weights 0.1,
with h_j = exp(-||x - c_j||^2 / (2 b^2)).

Guard against g_hat crossing zero: the true g is positive for |x1| < pi/2 and
bounded below by a known g_min > 0 (an assumption of every such design), so
the weights W2 are projected onto {W2 : W2^T h(x) >= g_min} at the current
state: whenever the law would leave g_hat below g_min, W2 moves along h by the
least amount that restores g_hat = g_min.  The control divides by that g_hat.
Both laws use the networks' outputs and the control of the current step and
are integrated with the control period (Euler).

Identifiability.  Along a tracked trajectory the control is a function of the
state, so the adaptive law can only learn the combination f + g u that the
tracking needs, not f and g separately: with the thesis's near-constant
features (width 15 against centres 0.25 apart) g_hat settles at the lower
bound while f_hat + g_hat u matches f + g u.  (Over the last 5 s of the thesis run
the constant pair that best explains f + g u is f_hat = 0, g_hat = 0.09 against a
true g of 1.46, with a residual under 1 %.)  The tests and docs/REPRODUCTION.md
show both.
"""

import numpy as np

from .base import Controller
from .rbf_network import RBFNetwork
from ..parameters import gain, Param


class PendulumRBF(Controller):
    """Adaptive backstepping with RBF estimates of f and g."""

    name = 'rbf_smc'
    PARAMS = (
        gain('k1', 35.0, 'step-1 gain k1 (thesis: 35) [1/s]',
             tune=(1.0, 100.0)),
        gain('k2', 35.0, 'step-2 gain k2 (thesis: 35) [1/s]',
             tune=(1.0, 100.0)),
        gain('gamma1', 500.0, 'adaptation gain of the f network (thesis: 500)',
             tune=(1.0, 2000.0)),
        gain('gamma2', 0.5, 'adaptation gain of the g network (thesis: 0.5)'),
        gain('n', 0.1, 'sigma-modification factor n (thesis: 0.1)'),
        gain('g_min', 1.0, 'known lower bound of g, kept on g_hat by projection', low=1e-9),
        Param('centres', (-0.5, -0.25, 0.0, 0.25, 0.5), 'centre values, the same on both '
              'inputs (thesis 4.47)', read_only=True, length=5),
        gain('width', 15.0, 'Gaussian width b (thesis: 15)', low=1e-9, read_only=True),
        gain('initial_weight', 0.1, 'initial value of every weight (thesis: 0.1)', low=None,
             read_only=True),
    )
    labels = ('e1', 'e2', 'f_hat', 'g_hat', 'w_norm')

    def reset(self):
        """Initialise both networks."""
        centres = np.repeat(np.asarray(self.params['centres'])[:, None], 2, axis=1)
        self.f_network = RBFNetwork(centres, self.params['width'], 1,
                                    self.params['initial_weight'])
        self.g_network = RBFNetwork(centres, self.params['width'], 1,
                                    self.params['initial_weight'])
        self.f_network.reset()
        self.g_network.reset()

    def _adapt(self, h, e1, e2, u, g_min):
        """Integrate law 4.42 over one period and project W2 (module docstring)."""
        xi_norm = np.sqrt(e1 ** 2 + e2 ** 2)[..., None]
        n = self.gains('n')[..., None]
        h_col = h[..., None]
        df = self.gains('gamma1')[..., None] * (h_col * e2[..., None]
                                                - n * xi_norm * self.f_network.weights)
        dg = self.gains('gamma2')[..., None] * (h_col * (e2 * u)[..., None]
                                                - n * xi_norm * self.g_network.weights)
        self.f_network.adapt(self.dt * df)
        self.g_network.adapt(self.dt * dg)
        shortfall = np.maximum(g_min - self.g_network.output(h), 0.0)[..., None]
        self.g_network.adapt(shortfall * h_col / np.sum(h * h, axis=-1)[..., None, None])

    def update(self, t, x, reference):
        """Return the control of 4.34 and adapt both networks by 4.42."""
        k1, k2, g_min = self.gains('k1'), self.gains('k2'), self.gains('g_min')
        # signals keep a trailing axis of one; weight updates add a node axis before it
        e1 = x[..., :1] - reference.position
        de1 = x[..., 1:] - reference.velocity
        x2d = reference.velocity - k1 * e1
        e2 = x[..., 1:] - x2d
        dx2d = reference.acceleration - k1 * de1
        h = self.f_network.features(x)
        f_hat = self.f_network.output(h)
        g_hat = np.maximum(self.g_network.output(h), g_min)  # the projection keeps W2 there
        u = (-e1 - f_hat + dx2d - k2 * e2) / g_hat

        if self.in_loop:  # the laws assume this controller closes the loop (base.in_loop)
            self._adapt(h, e1, e2, u, g_min)
        return u, {'e1': e1[..., 0], 'e2': e2[..., 0], 'f_hat': f_hat[..., 0],
                   'g_hat': g_hat[..., 0],
                   'w_norm': np.sqrt(self.f_network.weight_norm() ** 2
                                     + self.g_network.weight_norm() ** 2)}
