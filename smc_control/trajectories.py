"""
Reference trajectories with analytic derivatives.

The thesis drives the arm with q1d = sin(pi t), q2d = cos(pi t) (eq. 3.55) and
the pendulum with 0.1 sin(pi t) or 0.1 sin t (sections 4.1 and 4.4).  Every
joint follows ``offset + amplitude sin(omega t + phase)`` (kind ``sine``) or
``offset + amplitude [t >= step_time]`` (kind ``step``, zero derivatives).
"""

import math
from typing import NamedTuple

import numpy as np

from . import packed
from .parameters import Param


def params_for(n_joints: int, amplitude, omega, phase, offset, kind: str = 'sine'):
    """Return the reference parameter declarations for ``n_joints`` with these defaults."""
    return (
        Param('kind', kind, 'sine or step', choices=('sine', 'step')),
        Param('amplitude', tuple(amplitude), 'amplitude per joint [rad or m]',
              length=n_joints),
        Param('omega', tuple(omega), 'angular frequency per joint [rad/s]', low=0.0,
              length=n_joints),
        Param('phase', tuple(phase), 'phase per joint [rad]', length=n_joints),
        Param('offset', tuple(offset), 'offset per joint [rad or m]', length=n_joints),
        Param('step_time', 0.0, 'time of the step for kind step [s]', low=0.0),
    )


def arm_params(n_joints: int) -> tuple:
    """Return the arm reference of thesis 3.55 for n joints: sin(pi t) on odd, cos on even."""
    return params_for(n_joints, (1.0,) * n_joints, (math.pi,) * n_joints,
                      tuple(math.pi / 2 * (i % 2) for i in range(n_joints)),
                      (0.0,) * n_joints)


#: sin(pi t) and cos(pi t) = sin(pi t + pi/2) for the two arm joints (thesis 3.55).
ARM_PARAMS = arm_params(2)


def sine(t, amplitude, omega, phase, offset, velocity_amplitude, acceleration_amplitude, sin,
         cos):
    """
    Return offset + amplitude sin(omega t + phase) and its first two derivatives.

    One formula for numpy arrays (with numpy's functions) and for the
    compiled loop's floats (with ``math``'s); the derivatives' amplitudes come
    ready (amplitude omega and -amplitude omega^2).
    """
    angle = omega * t + phase
    sine = sin(angle)
    return (offset + amplitude * sine, velocity_amplitude * cos(angle),
            acceleration_amplitude * sine)


def step(t, amplitude, offset, step_time):
    """Return the position offset + amplitude [t >= step_time] (its derivatives are zero)."""
    return offset + amplitude * (t >= step_time)


class ReferencePoint(NamedTuple):
    """Desired position, velocity and acceleration per joint (at one time or sampled)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class Trajectory:
    """A per-joint sine or step reference built from a resolved parameter dict."""

    def __init__(self, params: dict):
        """Store the parameters as arrays."""
        self.kind = params['kind']
        self.amplitude = np.array(params['amplitude'], dtype=float)
        self.omega = np.array(params['omega'], dtype=float)
        self.phase = np.array(params['phase'], dtype=float)
        self.offset = np.array(params['offset'], dtype=float)
        self.step_time = float(params['step_time'])
        self._velocity_amplitude = self.amplitude * self.omega
        self._acceleration_amplitude = -self.amplitude * self.omega ** 2

    def __call__(self, t) -> ReferencePoint:
        """Evaluate the reference and its first two derivatives at time t (float or (..., 1))."""
        if self.kind == 'step':
            position = step(np.asarray(t), self.amplitude, self.offset, self.step_time)
            zero = np.zeros_like(position)
            return ReferencePoint(position, zero, zero.copy())
        return ReferencePoint(*sine(t, self.amplitude, self.omega, self.phase, self.offset,
                                    self._velocity_amplitude, self._acceleration_amplitude,
                                    np.sin, np.cos))

    def sample(self, times: np.ndarray) -> ReferencePoint:
        """Evaluate at every time of a 1-D array: fields of shape (len(times), n_joints)."""
        return self(np.asarray(times, dtype=float)[:, None])

    def compiled_params(self) -> np.ndarray:
        """
        Return the reference as the compiled loop reads it (``loop.compiled``), a row a joint.

        Columns: amplitude, omega, phase, offset, the velocity's and the
        acceleration's amplitude, the step time.
        """
        return packed.rows(self.amplitude, self.omega, self.phase, self.offset,
                           self._velocity_amplitude, self._acceleration_amplitude, self.step_time)

    def bounds(self) -> tuple:
        """Return the per-joint peaks of |position|, |velocity| and |acceleration|."""
        if self.kind == 'step':
            peak = np.maximum(np.abs(self.offset), np.abs(self.offset + self.amplitude))
            return peak, np.zeros_like(peak), np.zeros_like(peak)
        amplitude = np.abs(self.amplitude)
        return (np.abs(self.offset) + amplitude, amplitude * self.omega,
                amplitude * self.omega ** 2)
