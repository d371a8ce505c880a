"""
Switching terms of sliding mode control and their chattering-reducing variants.

``sign`` is the discontinuous term of the thesis (3.52, 3.74, 4.22).  It
chatters at the control rate in discrete time (thesis objective 1.8 e), so the
usual continuous approximations are offered too:

* ``saturation``: sat(s / phi), a boundary layer of width phi;
* ``tanh``: tanh(s / phi);
* ``super_twisting``: the second-order sliding mode algorithm (thesis 1.9 [6]),
  alpha sqrt|s| sgn(s) + w with dw/dt = beta sgn(s); the discontinuity acts on
  dw/dt only, so the term itself is continuous.  Its internal state w is
  integrated with the control period;
* ``implicit``: the backward-Euler (implicit) discretization of k sgn(s)
  (Acary and Brogliato, Systems & Control Letters 59(5), 2010; Huber, Acary,
  Brogliato and Plestan, CDC 2014).  On the nominal plant the law gives
  ds/dt = -k v with v in Sgn(s); solving s_next = s - h k v with v in Sgn(s_next)
  over one period h gives v = proj_[-1, 1](s / (h k)): the value that lands the
  predicted s on the surface when |s| <= h k, the full gain otherwise.  The
  sign law overshoots the surface every period (chattering from sampling, not
  from the law); this one does not, with no parameter beyond k.
* ``implicit_tde``: the implicit law with a time-delay estimate of what else
  moves s (Youcef-Toumi and Ito, ASME J. Dyn. Syst. Meas. Control 112(1),
  1990).  Whatever drove s over the last period besides the term, the
  disturbance and the law's own linear terms alike, is
  d = (s - s_prev) / h + T_prev, and it is cancelled as well:
  T = proj_[-k, k](s / h + d).  The implicit law leaves s about h d off the
  surface under a disturbance d (O(h)); this one about h^2 dd/dt (O(h^2)),
  still bounded by the gain, with no parameter beyond k.  Its memory
  m = T - s / h (so that s / h + d = 2 s / h + m) is kept between periods;
  the first period, with none before it, is the implicit law's.

Each returns the term that multiplies into the control law where the thesis
writes k sgn(s): ``gain * sgn(s)`` or a bounded approximation of it, and for
super-twisting its output (which carries its own gains).
"""

import numpy as np

from ..parameters import Param

KINDS = ('sign', 'saturation', 'tanh', 'super_twisting', 'implicit', 'implicit_tde')
SIGN, SATURATION, TANH, SUPER_TWISTING, IMPLICIT, IMPLICIT_TDE = range(len(KINDS))
#: the kinds whose width is the control period
PERIODIC = ('implicit', 'implicit_tde')
#: the kinds that are functions of s alone, with no state and no period in them
STATELESS = ('sign', 'saturation', 'tanh')


def params(n: int, alpha: float = 5.0, beta: float = 20.0):
    """Declare the switching-function choice for ``n`` sliding variables."""
    return (
        Param('switching', 'sign', 'switching function: ' + ', '.join(KINDS), choices=KINDS),
        Param('boundary_layer', 0.05, 'boundary layer width phi for saturation and tanh',
              low=1e-9),
        Param('st_alpha', (alpha,) * n, 'super-twisting proportional gain alpha', low=0.0),
        Param('st_beta', (beta,) * n, 'super-twisting integral gain beta', low=0.0),
    )


def term(settings, s, gain):
    """
    Return the switching term for s, settings = (kind, layer, alpha, integral), elementwise.

    ``KINDS[kind]`` names the function; the layer (:func:`layer`: the
    boundary layer width, or the control period for ``implicit``), the
    super-twisting gain alpha and its integrator w serve the kinds that use
    them.  The laws call this where the thesis writes k sgn(s).  One formula
    for every path: s and the gains are arrays (one run or a batch) or floats
    (the compiled loop, one joint at a time).
    """
    kind, layer, alpha, integral = settings
    if kind == SIGN:
        return gain * np.sign(s)
    if kind == SATURATION:
        return gain * np.minimum(np.maximum(s / layer, -1.0), 1.0)
    if kind == TANH:
        return gain * np.tanh(s / layer)
    if kind == IMPLICIT:  # k proj(s / (h k)), written so that k = 0 needs no division
        return np.minimum(np.maximum(s / layer, -gain), gain)
    if kind == IMPLICIT_TDE:  # the integral slot holds the memory m
        return np.minimum(np.maximum(2.0 * s / layer + integral, -gain), gain)
    return alpha * np.sqrt(np.abs(s)) * np.sign(s) + integral


def kind_in_use(kind, fresh):
    """Return the kind a period uses: ``implicit`` for implicit_tde with no memory yet."""
    return IMPLICIT if kind == IMPLICIT_TDE and fresh else kind


def memory(settings, s, gain):
    """Return the ``implicit_tde`` memory m = T - s / h for the next period, T = term(s)."""
    return term(settings, s, gain) - s / settings[1]


def layer(params: dict, dt: float):
    """Return the width :func:`term` divides s by: the period dt for implicit laws, else phi."""
    return dt if params['switching'] in PERIODIC else params['boundary_layer']


def integral_rate(s, beta):
    """Return dw/dt = beta sgn(s) of the super-twisting integrator."""
    return beta * np.sign(s)


class SwitchingTerm:
    """Evaluate the selected switching term, holding its state (super-twisting, implicit_tde)."""

    def __init__(self, dt: float):
        """Start with a zero super-twisting integrator and no implicit_tde memory."""
        self.dt = dt
        self.integral = 0.0
        self.memory = None

    def reset(self) -> None:
        """Clear the super-twisting integrator and the implicit_tde memory."""
        self.integral = 0.0
        self.memory = None

    def settings(self, params: dict) -> tuple:
        """Return the (kind, layer, alpha, integral) that :func:`term` takes."""
        kind = KINDS.index(params['switching'])
        if kind == SUPER_TWISTING:
            return kind, None, np.asarray(params['st_alpha']), self.integral
        return kind_in_use(kind, self.memory is None), layer(params, self.dt), None, self.memory

    def advance(self, s: np.ndarray, params: dict, gain) -> None:
        """Carry the term's state over one period from s and its ``gain`` (others hold none)."""
        if params['switching'] == 'super_twisting':
            beta = np.asarray(params['st_beta'])
            self.integral = self.integral + self.dt * integral_rate(s, beta)
        # a memory from before a change of law at run time would estimate with old periods
        self.memory = memory(self.settings(params), s, gain) \
            if params['switching'] == 'implicit_tde' else None
