"""
Cart and pole, nonlinear (thesis eqs. 4.10 to 4.11) and linearized (4.12 to 4.13).

The thesis measures theta from the hanging position and writes theta = pi + phi
for the upright one.  The state here is x = [cart position, phi, cart velocity,
dphi] with phi the pole angle from upright [rad]; substituting theta = pi + phi
into 4.10 and 4.11 gives

    (M + m) ddx + b dx - m l cos(phi) ddphi + m l dphi^2 sin(phi) = F
    (I + m l^2) ddphi - m g l sin(phi) = m l cos(phi) ddx

so a positive force F [N] accelerates the cart and phi alike, as in the
reduced ``pendulum`` model.  The linearization about phi = 0 is

    (M + m) ddx + b dx - m l ddphi = F
    (I + m l^2) ddphi - m g l phi = m l ddx

The thesis prints +m g l phi in 4.13, a sign slip: with it the upright
position would be stable.  l is the distance from the pivot to the pole's
centre of mass and I the pole's inertia about that centre.  With b = 0 and
F = 0 the energy 1/2 v^T M(phi) v + m g l cos(phi) is conserved.
"""

from dataclasses import dataclass

import numpy as np

from ..parameters import Param

PARAMS = (
    Param('linear', False, 'use the model linearized about upright (thesis 4.12 to 4.13)'),
    Param('M', 1.0, 'cart mass [kg]', low=1e-6),
    Param('m', 0.1, 'pole mass [kg]', low=1e-6),
    Param('l', 0.5, 'pivot to pole centre of mass [m]', low=1e-6),
    Param('I', 0.1 * 0.5 ** 2 / 3.0, 'pole inertia about its centre of mass [kg m^2]',
          low=0.0),
    Param('b', 0.1, 'cart viscous friction [N s/m]', low=0.0),
    Param('g', 9.8, 'gravitational acceleration [m/s^2]', low=0.0),
    Param('disturbance', False, 'add a force disturbance_amplitude sin(disturbance_omega t) '
          'on the cart'),
    Param('disturbance_amplitude', 1.0, 'disturbance force amplitude [N]', low=0.0),
    Param('disturbance_omega', 2.0, 'disturbance angular frequency [rad/s]', low=0.0),
)


@dataclass
class CartPole:
    """The cart-pole; state x = [x, phi, dx, dphi], input u = [cart force]."""

    M: float = 1.0
    m: float = 0.1
    l: float = 0.5
    I: float = 0.1 * 0.5 ** 2 / 3.0
    b: float = 0.1
    g: float = 9.8
    linear: bool = False
    disturbance_amplitude: float = 0.0
    disturbance_omega: float = 2.0

    n_joints = 2
    joint_names = ('cart', 'pole')

    @classmethod
    def from_params(cls, params: dict, nominal: bool = False) -> 'CartPole':
        """Build from the ``PARAMS`` dict; ``nominal`` drops the disturbance."""
        amplitude = params['disturbance_amplitude'] if params['disturbance'] and not nominal \
            else 0.0
        return cls(M=params['M'], m=params['m'], l=params['l'], I=params['I'],
                   b=params['b'], g=params['g'], linear=params['linear'],
                   disturbance_amplitude=amplitude,
                   disturbance_omega=params['disturbance_omega'])

    def accelerations(self, x: np.ndarray, force) -> tuple:
        """Return (ddx, ddphi) for state x (shape (..., 4)) and force (shape (...))."""
        phi, dx, dphi = x[..., 1], x[..., 2], x[..., 3]
        ml = self.m * self.l
        if self.linear:
            cos_phi, sin_phi, centrifugal = 1.0, phi, 0.0
        else:
            cos_phi, sin_phi = np.cos(phi), np.sin(phi)
            centrifugal = ml * dphi ** 2 * sin_phi
        # [[M + m, -ml cos], [-ml cos, I + ml^2]] [ddx, ddphi] = [r1, r2]
        a11, a12, a22 = self.M + self.m, -ml * cos_phi, self.I + ml * self.l
        r1 = force - self.b * dx - centrifugal
        r2 = ml * self.g * sin_phi
        det = a11 * a22 - a12 * a12
        return (a22 * r1 - a12 * r2) / det, (a11 * r2 - a12 * r1) / det

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return dx/dt under cart force u (shape (..., 1)) plus the disturbance force."""
        force = u[..., 0] + self.disturbance_amplitude * np.sin(self.disturbance_omega * t)
        ddx, ddphi = self.accelerations(x, force)
        return np.stack((x[..., 2], x[..., 3], ddx, ddphi), axis=-1)

    def linear_matrices(self) -> tuple:
        """Return (A, B) of the linearized model, dx/dt = A x + B u."""
        linear = CartPole(self.M, self.m, self.l, self.I, self.b, self.g, linear=True)
        # The linear model's derivative is linear in (x, u): read A and B off unit inputs.
        a_matrix = linear.derivative(0.0, np.eye(4), np.zeros((4, 1))).T
        b_matrix = linear.derivative(0.0, np.zeros((1, 4)), np.ones((1, 1))).T
        return a_matrix, b_matrix

    def energy(self, x: np.ndarray) -> np.ndarray:
        """Kinetic plus potential energy of the nonlinear model."""
        phi, dx, dphi = x[..., 1], x[..., 2], x[..., 3]
        ml = self.m * self.l
        kinetic = 0.5 * ((self.M + self.m) * dx ** 2 - 2.0 * ml * np.cos(phi) * dx * dphi
                         + (self.I + ml * self.l) * dphi ** 2)
        return kinetic + ml * self.g * np.cos(phi)
