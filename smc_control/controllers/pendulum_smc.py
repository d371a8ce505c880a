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


def sliding_variable(c1, e1, de1):
    """Return s = c1 e1 + de1 (4.18), elementwise."""
    return c1 * e1 + de1


def force(f, b, e1, de1, s, ref_acc, c1, c2, offset, switch):
    """Return u = (-f - c2 s - e1 - c1 de1 + ddr - eta sw(s)) / (b + offset) (4.22)."""
    return (-f - c2 * s - e1 - c1 * de1 + ref_acc - switch) / (b + offset)


class PendulumSMC(SlidingModeController):
    """Backstepping sliding mode control of the pole angle."""

    name = 'smc'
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
        c1, c2 = self.gains('c1'), self.gains('c2')
        # signals keep a trailing axis of one, like the arm's per-joint vectors
        e1 = x[..., :1] - reference.position
        de1 = x[..., 1:] - reference.velocity
        s = sliding_variable(c1, e1, de1)
        switch = self.switching_term(s, self.gains('eta'))
        u = force(self.model.drift(x)[..., None], self.model.input_gain(x)[..., None], e1, de1,
                  s, reference.acceleration, c1, c2, self.gains('gain_offset'), switch)
        return u, {'s': s[..., 0]}
