"""
The interface every controller implements, and its parameter handling.

A controller is built with the nominal plant model it may use, the control
period ``dt``, its parameter dict and the run's reference trajectory (for
controllers that place RBF centres along it).  ``reset`` clears its internal
state; ``update(t, x, reference)`` is called once per control step and returns
the effort and a dict of internals, keyed by ``labels``; ``close`` once when the
run ends (offline after its last step, on the ROS graph at shutdown).  Every
array argument may carry leading batch dimensions (x of shape (..., n_states)),
which the batched simulator uses.
"""

from dataclasses import replace
from typing import Dict, Sequence, Tuple

import numpy as np

from . import switching
from ..parameters import Param, resolve
from ..trajectories import ReferencePoint, Trajectory


class Controller:
    """Base class: parameter storage, validation and runtime changes."""

    #: registry name, e.g. 'smc'
    name = ''
    #: declared parameters
    PARAMS: Sequence[Param] = ()
    #: names of the internals returned by ``update``
    labels: Tuple[str, ...] = ()
    #: whether this controller's effort drives the plant (the ROS node sets it from the
    #: plant's active controller; offline the controller simulated is always in the loop).
    #: Out of the loop, integrators and adaptive laws pause: their convergence arguments
    #: assume the loop is closed, and run open loop on another controller's trajectory
    #: they wind up or drift.
    in_loop = True
    #: a compiled form's gains, in the order its law function reads them (``apply_law``)
    GAINS: Tuple[str, ...] = ()
    #: whether the law keeps nothing between periods besides its switching term's state
    #: (no integrator, adaptation or estimate of its own; see :meth:`stateless`)
    STATIC = False

    def __init__(self, model, dt: float, params: dict = None,
                 trajectory: Trajectory = None):
        """Validate ``params`` against ``PARAMS`` and reset."""
        self.model = model
        self.dt = float(dt)
        self.trajectory = trajectory
        self.params = resolve(self.PARAMS, params or {}, self.name)
        self._declared = {p.name: p for p in self.PARAMS}
        self._gain_arrays = {}
        self.reset()

    def gains(self, name: str) -> np.ndarray:
        """Return a parameter as a read-only float array (per-joint gains broadcast on batches)."""
        value = self.params[name]
        cached = self._gain_arrays.get(name)
        if cached is not None and cached[0] is value:  # converted once per value, not per step
            return cached[1]
        array = np.array(value, dtype=float)
        array.flags.writeable = False
        self._gain_arrays[name] = (value, array)
        return array

    def set_param(self, name: str, value) -> None:
        """Change a parameter at runtime; read-only or invalid values raise ValueError."""
        if name not in self._declared:
            raise ValueError(f'{self.name} has no parameter {name!r}; valid: '
                             f'{", ".join(sorted(self._declared))}')
        declared = self._declared[name]
        if declared.read_only:
            raise ValueError(f'{self.name}.{name} is read-only (structural); '
                             'restart the controller to change it')
        self.params[name] = declared.validate(value)

    def reset(self) -> None:
        """Clear the controller's internal state (integrators, weights)."""

    def stateless(self) -> bool:
        """Return whether the effort is a function of time, state and reference alone."""
        return self.STATIC

    def update(self, t: float, x: np.ndarray,
               reference: ReferencePoint) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
        """Return (effort, internals) for state x at time t."""
        raise NotImplementedError

    def apply_law(self, law, q, dq, reference: ReferencePoint, *model_terms):
        """
        Return what ``law`` returns for this state and reference: (output, sliding variable).

        ``law(q, dq, q_d, dq_d, ddq_d, g, switch, *model_terms)`` is a
        module's statement of the control law, which the compiled loop calls
        too; g holds the gains named in ``GAINS``, in that order.
        """
        gains = tuple(self.gains(name) for name in self.GAINS)
        return law(q, dq, reference.position, reference.velocity, reference.acceleration, gains,
                   self.switch_settings(), *model_terms)

    def switch_settings(self):
        """Return the switching settings a law takes (``switching.term``): none here."""

    def close(self) -> None:
        """End the run: write what the controller keeps between runs (learned weights)."""


class SlidingModeController(Controller):
    """
    A controller with a switching term (``switching.SwitchingTerm``), reset with it.

    ``SWITCH_GAIN`` names the gain of ``GAINS`` that multiplies the term in
    the law (a controller that calls ``switching_term`` gives it there).
    """

    SWITCH_GAIN = ''

    def reset(self) -> None:
        """Clear the switching term's state (super-twisting, implicit_tde)."""
        self.switch = switching.SwitchingTerm(self.dt)

    def stateless(self) -> bool:
        """Return whether the law is static and its switching term keeps no state."""
        return self.STATIC and self.params['switching'] in switching.STATELESS

    def switch_settings(self) -> tuple:
        """Return the selected switching function's settings (``switching.term``)."""
        return self.switch.settings(self.params)

    def apply_law(self, law, q, dq, reference: ReferencePoint, *model_terms):
        """Evaluate the law as ``Controller.apply_law``, then advance the switching term."""
        output, s = super().apply_law(law, q, dq, reference, *model_terms)
        self.advance(s, self.gains(self.SWITCH_GAIN))
        return output, s

    def advance(self, s: np.ndarray, gain) -> None:
        """Carry the switching term's state over one period (held out of the loop)."""
        if self.in_loop:
            self.switch.advance(s, self.params, gain)

    def switching_term(self, s: np.ndarray, gain) -> np.ndarray:
        """Return the selected switching term for s and carry its state on."""
        value = switching.term(self.switch_settings(), s, gain)
        self.advance(s, gain)
        return value


class PerJoint:
    """
    Mixin of the arm controllers: n joints, every list-valued parameter one value per joint.

    ``joint_signals`` name the internals reported per joint (``s`` gives s1 ... sn),
    ``other_signals`` the rest; :meth:`for_joints` declares the same law for
    another number of joints (a URDF arm), each per-joint default repeated.
    """

    n_joints = 2
    joint_signals: Tuple[str, ...] = ('s',)
    other_signals: Tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs):
        """Derive the internals' labels from the signals and the joint count."""
        super().__init_subclass__(**kwargs)
        cls.labels = tuple(f'{name}{i + 1}' for name in cls.joint_signals
                           for i in range(cls.n_joints)) + tuple(cls.other_signals)

    @classmethod
    def for_joints(cls, n: int) -> type:
        """Return this controller declared for ``n`` joints (the class itself for its own n)."""
        if n == cls.n_joints:
            return cls
        params = tuple(replace(p, default=(p.default[0],) * n, length=None)
                       if p.kind == 'float_list' else p for p in cls.PARAMS)
        # law_of: the class whose law this one states (the compiled loop's registry knows it)
        return type(cls.__name__, (cls,), {'PARAMS': params, 'n_joints': n,
                                           '__doc__': cls.__doc__, 'law_of': cls})

    def internals(self, **signals) -> Dict[str, np.ndarray]:
        """Return the internals: per-joint signals split into their joints, the others as given."""
        values = {}
        for name in self.joint_signals:
            signal = signals[name]
            for i in range(self.n_joints):
                values[f'{name}{i + 1}'] = signal[..., i]
        for name in self.other_signals:
            values[name] = signals[name]
        return values


class Passive(Controller):
    """Zero effort: the passive plant (controller ``none``)."""

    name = 'none'
    STATIC = True

    def __init__(self, model, dt, params=None, trajectory=None, n_inputs: int = None):
        """Remember how many inputs to drive with zeros."""
        self.n_inputs = n_inputs or model.n_joints
        super().__init__(model, dt, params, trajectory)

    def update(self, t, x, reference):
        """Return zeros."""
        return np.zeros(x.shape[:-1] + (self.n_inputs,)), {}
