"""
One-link inverted pendulum on a cart, reduced to the pole (thesis eqs. 4.1 to 4.2).

    dx1 = x2
    dx2 = f(x) + b(x) u + d(x, t)

    f(x) = (g sin x1 - m l x2^2 cos x1 sin x1 / (mc + m)) / (l (4/3 - m cos^2 x1 / (mc + m)))
    b(x) = (cos x1 / (mc + m)) / (l (4/3 - m cos^2 x1 / (mc + m)))

Convention: x1 is the pole angle from upright [rad], positive in the sense in
which a positive force u [N] on the cart accelerates it (b > 0 for |x1| < pi/2);
l is the half length of a uniform pole, so its inertia about the centre is
m l^2 / 3.  The equations are those of the full cart-pole (``cartpole``) with
no cart friction after eliminating the cart through conservation of horizontal
momentum, so with u = d = 0 the reduced energy

    E = 1/2 m l^2 (4/3 - m cos^2 x1 / (mc + m)) x2^2 + m g l cos x1

is conserved (a test checks this).
"""

from dataclasses import dataclass

import numpy as np

from .. import packed
from ..parameters import Param

PARAMS = (
    Param('g', 9.8, 'gravitational acceleration [m/s^2]', low=0.0),
    Param('mc', 1.0, 'cart mass [kg]', low=1e-6),
    Param('m', 0.1, 'pole mass [kg]', low=1e-6),
    Param('l', 0.5, 'half length of the pole [m]', low=1e-6),
    Param('disturbance', False, 'add d(t) = disturbance_amplitude sin(disturbance_omega t) '
          'to the angular acceleration'),
    Param('disturbance_amplitude', 0.1, 'bound D of the disturbance [rad/s^2]', low=0.0),
    Param('disturbance_omega', 1.0, 'angular frequency of the disturbance [rad/s]', low=0.0),
)


def configuration_terms(angle, cos, sin):
    """
    Return (cos x1, sin x1), what f and b read of the angle (thesis 4.2).

    Split from the equations below so that a loop which needs the plant and a
    controller's nominal model at one angle evaluates them once.
    """
    return cos(angle), sin(angle)


def effective_length(cos_angle, constants):
    """Return l (4/3 - m cos^2 x1 / (mc + m)), the denominator of f and b (thesis 4.2)."""
    _, mc, m, length = constants
    return length * (4.0 / 3.0 - m * cos_angle ** 2 / (mc + m))


def drift(terms, rate, constants):
    """
    Return f(x) of thesis 4.2; terms from :func:`configuration_terms`, constants = (g, mc, m, l).

    One formula for every path: arrays of samples or batch members with
    numpy's functions, or the compiled loop's floats with ``math``'s.
    """
    g, mc, m, length = constants
    cos_angle, sin_angle = terms
    numerator = g * sin_angle - (m * length * rate ** 2 * cos_angle * sin_angle / (mc + m))
    return numerator / effective_length(cos_angle, constants)


def input_gain(terms, constants):
    """Return b(x) of thesis 4.2; constants = (g, mc, m, l)."""
    _, mc, m, _ = constants
    return (terms[0] / (mc + m)) / effective_length(terms[0], constants)


def disturbance(t, amplitude, omega, sin):
    """Return d(t) = D sin(omega t)."""
    return amplitude * sin(omega * t)


def acceleration(t, terms, rate, u, constants, amplitude, omega, sin):
    """Return dx2 = f(x) + b(x) u + d(t) (thesis 4.2)."""
    return (drift(terms, rate, constants) + input_gain(terms, constants) * u
            + disturbance(t, amplitude, omega, sin))


@dataclass
class InvertedPendulum:
    """The pendulum of thesis 4.1 to 4.2; state x = [angle, rate], input u = cart force."""

    g: float = 9.8
    mc: float = 1.0
    m: float = 0.1
    l: float = 0.5
    disturbance_amplitude: float = 0.0
    disturbance_omega: float = 1.0

    n_joints = 1
    joint_names = ('pole',)

    @classmethod
    def from_params(cls, params: dict, nominal: bool = False) -> 'InvertedPendulum':
        """Build from the ``PARAMS`` dict; ``nominal`` drops the disturbance."""
        amplitude = params['disturbance_amplitude'] if params['disturbance'] and not nominal \
            else 0.0
        return cls(g=params['g'], mc=params['mc'], m=params['m'], l=params['l'],
                   disturbance_amplitude=amplitude,
                   disturbance_omega=params['disturbance_omega'])

    @property
    def _constants(self) -> tuple:
        return self.g, self.mc, self.m, self.l

    def drift(self, x: np.ndarray) -> np.ndarray:
        """Return f(x) of thesis 4.2 for x of shape (..., 2)."""
        return drift(configuration_terms(x[..., 0], np.cos, np.sin), x[..., 1], self._constants)

    def input_gain(self, x: np.ndarray) -> np.ndarray:
        """Return b(x) of thesis 4.2 (the thesis's g(x) in 4.33 to 4.37)."""
        return input_gain(configuration_terms(x[..., 0], np.cos, np.sin), self._constants)

    def disturbance(self, t: float) -> float:
        """Return d(t), bounded by ``disturbance_amplitude``."""
        return disturbance(t, self.disturbance_amplitude, self.disturbance_omega, np.sin)

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return dx/dt for x = [angle, rate] under cart force u (shape (..., 1))."""
        accel = acceleration(t, configuration_terms(x[..., 0], np.cos, np.sin), x[..., 1],
                             u[..., 0], self._constants, self.disturbance_amplitude,
                             self.disturbance_omega, np.sin)
        return np.stack((x[..., 1], accel), axis=-1)

    def compiled_params(self, members: int = 1) -> np.ndarray:
        """
        Return the pendulum as the compiled loop reads it: g, mc, m, l, D, omega per row.

        One row serves every member where the pendulum is the same for all ``members``.
        """
        return packed.rows(*self._constants, self.disturbance_amplitude, self.disturbance_omega)

    def energy(self, x: np.ndarray) -> np.ndarray:
        """Return the reduced energy of the module docstring, conserved for u = d = 0."""
        angle, rate = x[..., 0], x[..., 1]
        inertia = self.m * effective_length(np.cos(angle), self._constants) * self.l
        return 0.5 * inertia * rate ** 2 + self.m * self.g * self.l * np.cos(angle)
