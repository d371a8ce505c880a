"""
Backstepping sliding mode control of the inverted pendulum (thesis eqs. 4.14 to 4.23).

With e1 = x1 - r (4.14) and the sliding variable s = c1 e1 + de1 (4.18), the
Lyapunov function V2 = 1/2 e1^2 + 1/2 s^2 (4.20) and
ds = f + b u + d + c1 de1 - ddr, the control law is

    u = (-f - c2 s - e1 - c1 de1 + ddr - eta sw(s)) / b

so that dV2 = -c1 e1^2 - c2 s^2 + s d - eta |s| <= 0 for eta >= D >= |d|
(4.23, with sw = sgn).  The thesis prints "- eta |s|" inside 4.22; that term
would not give 4.23 (it needs s times the term to be eta |s|), so the switching
term here is -eta sgn(s), or a smoothed version of it.

Liu's chap6_1 example, which 5.2.1 follows, divides by b(x) + 0.001
(``gain_offset``) and uses c2 = 35 and eta = D + 0.1 against a disturbance of
bound D = 10 (the scenario ``liu_chap6_1`` of ``reproduce``).
"""

from . import switching
from .base import SlidingModeController
from ..parameters import gain


def law(x1, x2, r, dr, ddr, g, switch, f, b):
    """
    Return (u, s) of 4.22 with e1 = x1 - r and s = c1 e1 + de1 (4.14, 4.18), elementwise.

    u = (-f - c2 s - e1 - c1 de1 + ddr - eta sw(s)) / (b + offset), with f and
    b the nominal pendulum's drift and input gain at the state; g holds the
    values of ``PendulumSMC.GAINS``.
    """
    e1 = x1 - r
    de1 = x2 - dr
    s = g[0] * e1 + de1
    switched = switching.term(switch, s, g[2])
    return (-f - g[1] * s - e1 - g[0] * de1 + ddr - switched) / (b + g[3]), s


class PendulumSMC(SlidingModeController):
    """Backstepping sliding mode control of the pole angle."""

    name = 'smc'
    GAINS = ('c1', 'c2', 'eta', 'gain_offset')
    STATIC = True
    SWITCH_GAIN = 'eta'
    PARAMS = (
        gain('c1', 35.0, 'step-1 gain c1 (thesis: 35) [1/s]',
             tune=(1.0, 100.0)),
        gain('c2', 15.0, 'step-2 gain c2 (thesis: 15) [1/s]',
             tune=(1.0, 100.0)),
        gain('eta', 0.2, 'switching gain eta >= D [rad/s^2]',
             tune=(0.0, 5.0)),
        gain('gain_offset', 0.0, 'added to b(x) where the law divides by it (Liu chap6_1: '
             '0.001) [rad/(N s^2)]'),
    ) + switching.params(1, alpha=2.0, beta=5.0)
    labels = ('s',)

    def update(self, t, x, reference):
        """Return the cart force of 4.22 (switching term corrected) and s."""
        # signals keep a trailing axis of one, like the arm's per-joint vectors
        u, s = self.apply_law(law, x[..., :1], x[..., 1:], reference,
                              self.model.drift(x)[..., None], self.model.input_gain(x)[..., None])
        return u, {'s': s[..., 0]}
