"""
Two-link planar arm in the p-vector form of thesis eqs. 3.81 to 3.85.

Convention (derived from the Lagrangian, thesis 3.24 to 3.26): joint angles are
measured from the horizontal, so gravity enters through cosines, and

    H(q) ddq + C(q, dq) dq + G(q) = tau - F(dq) - tau_d            (3.81)

    H = [[p1 + p2 + 2 p3 cos q2,  p2 + p3 cos q2],
         [p2 + p3 cos q2,         p2            ]]
    C = [[-p3 dq2 sin q2,  -p3 (dq1 + dq2) sin q2],
         [ p3 dq1 sin q2,   0                    ]]
    G = [p4 g cos q1 + p5 g cos(q1 + q2),  p5 g cos(q1 + q2)]

The thesis prints H21 = p2 + 2 p3 cos q2 (3.82; H must be symmetric), C11 with
q2 in place of dq2 (3.83), and for the term -mu (2 dq1 dq2 + dq2^2) sin q2 of 3.30
theta1 in place of sin(theta2), no minus sign and theta1 without its dot; the forms
above are the ones the Lagrange equations 3.24 and 3.25 give.  For point masses
m1, m2 at the ends of links of lengths l1, l2 the p-vector is

    p = [(m1 + m2) l1^2, m2 l2^2, m2 l1 l2, (m1 + m2) l1, m2 l2],

and with the potential energy U = g (p4 sin q1 + p5 sin(q1 + q2)) one has
G = dU/dq, so H, C and G form one consistent Lagrangian system for any p.
"""

from dataclasses import dataclass
import math

import numpy as np

from .. import packed
from ..parameters import Param

#: The p-vector of thesis 3.85 (Liu's arm).
LIU_P = (2.9, 0.76, 0.87, 3.04, 0.87)

PARAMS = (
    Param('model', 'point_mass', 'point_mass: p from m1, m2, l1, l2 (thesis 3.55); '
          'p_vector: the p parameter (thesis 3.85)', choices=('point_mass', 'p_vector')),
    Param('m1', 1.0, 'mass at the end of link 1 [kg]', low=1e-6),
    Param('m2', 1.0, 'mass at the end of link 2 [kg]', low=1e-6),
    Param('l1', 1.0, 'length of link 1 [m]', low=1e-6),
    Param('l2', 1.0, 'length of link 2 [m]', low=1e-6),
    Param('p', LIU_P, 'p-vector [p1..p5] (thesis 3.85), used when model is p_vector',
          low=0.0),
    Param('g', 9.8, 'gravitational acceleration [m/s^2]', low=0.0),
    Param('friction', False, 'apply F = friction_coeff sgn(dq) (thesis 3.85)'),
    Param('friction_coeff', 0.02, 'Coulomb friction torque [N m]', low=0.0),
    Param('disturbance', False, 'apply tau_d = disturbance_amplitude sin t (thesis 3.85)'),
    Param('disturbance_amplitude', 0.2, 'disturbance torque amplitude [N m]', low=0.0),
)


def point_mass_p(m1: float, m2: float, l1: float, l2: float) -> np.ndarray:
    """Return the p-vector of a point-mass arm (from thesis 3.24 to 3.26); arrays give (5, B)."""
    m1, m2, l1, l2 = (np.asarray(v, dtype=float) for v in (m1, m2, l1, l2))
    if m1.ndim or m2.ndim or l1.ndim or l2.ndim:  # batch members: one column each
        m1, m2, l1, l2 = np.broadcast_arrays(m1, m2, l1, l2)
    return np.array([(m1 + m2) * l1 ** 2, m2 * l2 ** 2, m2 * l1 * l2,
                     (m1 + m2) * l1, m2 * l2])


@dataclass
class TwoLinkArm:
    """
    The arm of thesis 3.81; state x = [q1, q2, dq1, dq2], input tau = [tau1, tau2].

    ``p`` may have shape (5,) or (5, B): with the latter (and ``friction_coeff``,
    ``disturbance_amplitude`` scalars or shape (B,)) every method evaluates B
    different arms at once on states of shape (B, 4).
    """

    p: np.ndarray
    g: float = 9.8
    friction_coeff: float = 0.0
    disturbance_amplitude: float = 0.0

    n_joints = 2
    joint_names = ('joint1', 'joint2')

    def __post_init__(self):
        """Store p as a float array and check it describes a physical (positive) inertia."""
        self.p = np.asarray(self.p, dtype=float)
        self._p_floats = tuple(self.p.tolist()) if self.p.ndim == 1 else None
        p1, p2, p3 = self._p_floats[:3] if self._p_floats else self.p[:3]
        if not np.all((p2 > 0) & (p1 * p2 > p3 ** 2)):
            raise ValueError('p does not give a positive definite H(q) for every q2 '
                             '(need p2 > 0 and p1 p2 > p3^2)')
        self._loads = ((_on(self.friction_coeff), self.friction_coeff),
                       (_on(self.disturbance_amplitude), self.disturbance_amplitude))

    @classmethod
    def from_params(cls, params: dict, nominal: bool = False) -> 'TwoLinkArm':
        """Build from the ``PARAMS`` dict; ``nominal`` drops friction and disturbance."""
        if params['model'] == 'point_mass':
            p = point_mass_p(params['m1'], params['m2'], params['l1'], params['l2'])
        else:
            p = np.array(params['p'])
        friction = params['friction_coeff'] if params['friction'] and not nominal else 0.0
        disturbance = (params['disturbance_amplitude']
                       if params['disturbance'] and not nominal else 0.0)
        return cls(p=p, g=params['g'], friction_coeff=friction,
                   disturbance_amplitude=disturbance)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """
        Inertia matrix H(q), symmetric positive definite (thesis 3.82, corrected).

        Like every method here it accepts leading batch dimensions: q has shape
        (..., 2) and the result (..., 2, 2).
        """
        p1, p2, p3 = self.p[:3]
        c2 = np.cos(q[..., 1])
        h12 = p2 + p3 * c2
        return _matrix(p1 + p2 + 2.0 * p3 * c2, h12, h12, p2 + 0.0 * c2)

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal matrix C(q, dq) with dH/dt - 2C skew (thesis 3.83, corrected)."""
        p3 = self.p[2]
        s2 = np.sin(q[..., 1])
        return _matrix(-p3 * dq[..., 1] * s2, -p3 * (dq[..., 0] + dq[..., 1]) * s2,
                       p3 * dq[..., 0] * s2, np.zeros_like(s2))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q) = dU/dq (thesis 3.84)."""
        p4, p5 = self.p[3:5]
        c12 = self.g * p5 * np.cos(q[..., 0] + q[..., 1])
        return np.stack((p4 * self.g * np.cos(q[..., 0]) + c12, c12), axis=-1)

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Coulomb friction F(dq) = c sgn(dq) (thesis 3.85)."""
        return self.friction_coeff * np.sign(dq)

    def disturbance(self, t: float) -> np.ndarray:
        """External disturbance tau_d(t) = a [sin t, sin t] (thesis 3.85)."""
        return np.full(2, self.disturbance_amplitude * np.sin(t))

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return dx/dt for x = [q1, q2, dq1, dq2] under joint torques u (thesis 3.81)."""
        if x.ndim == 1 and np.ndim(u) == 1:
            return np.array(self.derivative_floats(t, x.tolist(), u.tolist()))
        dq1, dq2 = x[..., 2], x[..., 3]
        terms = configuration_terms(x[..., 0], x[..., 1], np.cos, np.sin)
        ddq1, ddq2 = accelerations(t, terms, dq1, dq2, u[..., 0], u[..., 1], self.p, self.g,
                                   self._loads[0], self._loads[1], np.sin, np.sign)
        out = np.empty(np.shape(ddq1) + (4,))
        out[..., 0], out[..., 1], out[..., 2], out[..., 3] = dq1, dq2, ddq1, ddq2
        return out

    def derivative_floats(self, t: float, x, u) -> tuple:
        """
        Return dx/dt of one arm as a tuple, for x and u given as sequences of floats.

        The fixed-step integrator's hot path: Python floats and ``math`` are
        several times faster than numpy on four numbers.
        """
        q1, q2, dq1, dq2 = x
        ddq1, ddq2 = accelerations(t, configuration_terms(q1, q2, math.cos, math.sin), dq1, dq2,
                                   u[0], u[1], self._p_floats, self.g, self._loads[0],
                                   self._loads[1], math.sin, _sign)
        return dq1, dq2, ddq1, ddq2

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Return H(q) ddq + C(q, dq) dq + G(q), the torque that gives ddq (no F, tau_d)."""
        if q.ndim == 1 and np.ndim(dq) == 1 and np.ndim(ddq) == 1:  # floats for one arm
            (q1, q2), (dq1, dq2), (a1, a2) = q.tolist(), dq.tolist(), ddq.tolist()
            return np.array(inverse_dynamics(configuration_terms(q1, q2, math.cos, math.sin),
                                             dq1, dq2, a1, a2, self._p_floats, self.g))
        tau1, tau2 = inverse_dynamics(configuration_terms(q[..., 0], q[..., 1], np.cos, np.sin),
                                      dq[..., 0], dq[..., 1], ddq[..., 0], ddq[..., 1], self.p,
                                      self.g)
        out = np.empty(np.broadcast_shapes(np.shape(tau1), np.shape(tau2)) + (2,))
        out[..., 0], out[..., 1] = tau1, tau2
        return out

    def compiled_params(self, members: int = 1) -> np.ndarray:
        """
        Return the arm as the compiled loop reads it (``loop.compiled``), a row a member.

        One row serves every member where the arm is the same for all ``members``.

        Columns: p1..p5, g, then friction (on, coefficient) and disturbance (on, amplitude).
        """
        (friction, coeff), (disturbance, amplitude) = self._loads
        return packed.rows(*self.p, self.g, float(friction), coeff,
                           float(disturbance), amplitude)

    def energy(self, x: np.ndarray) -> np.ndarray:
        """Kinetic plus potential energy, conserved when u, F and tau_d vanish."""
        q, dq = x[..., :2], x[..., 2:]
        p4, p5 = self.p[3:5]
        potential = self.g * (p4 * np.sin(q[..., 0]) + p5 * np.sin(q[..., 0] + q[..., 1]))
        kinetic = 0.5 * np.einsum('...i,...ij,...j->...', dq, self.mass_matrix(q), dq)
        return kinetic + potential


def configuration_terms(q1, q2, cos, sin):
    """
    Return (cos q1, cos q2, sin q2, cos(q1 + q2)): what H, C and G read of q (3.82 to 3.84).

    Split from the equations below so that a loop which needs two arms (the
    plant and a controller's nominal model) at one configuration evaluates them once.
    """
    return cos(q1), cos(q2), sin(q2), cos(q1 + q2)


def accelerations(t, terms, dq1, dq2, u1, u2, p, g, friction, disturbance, sin, sign):
    """
    Solve H ddq = tau - C dq - G - F - tau_d, written out per joint (3.81).

    One formula for every path: the arguments are floats (with ``math``),
    arrays of batch members (with numpy's functions) or the compiled loop's
    floats; ``terms`` are :func:`configuration_terms`; ``friction`` and
    ``disturbance`` are (on, coefficient) pairs.
    """
    p1, p2, p3, p4, p5 = p
    c1, c2, s2, c12 = terms
    g12 = g * p5 * c12
    rhs1 = u1 + p3 * s2 * (2.0 * dq1 + dq2) * dq2 - p4 * g * c1 - g12
    rhs2 = u2 - p3 * s2 * dq1 * dq1 - g12
    on, coeff = friction
    if on:
        rhs1 = rhs1 - coeff * sign(dq1)
        rhs2 = rhs2 - coeff * sign(dq2)
    on, amplitude = disturbance
    if on:
        rhs1 = rhs1 - amplitude * sin(t)
        rhs2 = rhs2 - amplitude * sin(t)
    h11 = p1 + p2 + 2.0 * p3 * c2
    h12 = p2 + p3 * c2
    det = h11 * p2 - h12 * h12
    return (p2 * rhs1 - h12 * rhs2) / det, (h11 * rhs2 - h12 * rhs1) / det


def inverse_dynamics(terms, dq1, dq2, a1, a2, p, g):
    """Return (tau1, tau2) = H(q) ddq + C(q, dq) dq + G(q), written out (3.81 without F, tau_d)."""
    p1, p2, p3, p4, p5 = p
    c1, c2, s2, c12 = terms
    g12 = g * p5 * c12
    h12 = p2 + p3 * c2
    tau1 = ((p1 + p2 + 2.0 * p3 * c2) * a1 + h12 * a2
            - p3 * s2 * dq2 * (2.0 * dq1 + dq2) + p4 * g * c1 + g12)
    tau2 = h12 * a1 + p2 * a2 + p3 * s2 * dq1 * dq1 + g12
    return tau1, tau2


def _on(coefficient) -> bool:
    """Return whether a load's coefficient (a number, or one per batch member) is ever nonzero."""
    return bool(coefficient) if isinstance(coefficient, float) else bool(np.any(coefficient))


def _sign(value: float) -> float:
    """Return the sign of a float as numpy does (0 at 0)."""
    return (value > 0.0) - (value < 0.0)


def _matrix(a11, a12, a21, a22) -> np.ndarray:
    """Stack four (...)-shaped entries into a (..., 2, 2) matrix."""
    return np.stack((np.stack((a11, a12), axis=-1), np.stack((a21, a22), axis=-1)), axis=-2)
