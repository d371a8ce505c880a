"""
The parts every closed loop shares: RK4 integration, saturation and hold, divergence.

Each control period dt = 1 / rate starts with the controller computing the
effort from the sampled state and the reference at that instant; the effort
is saturated at ``effort_limit`` and held constant (zero-order hold) while
``substeps`` classical Runge-Kutta steps advance the plant by dt.  No
adaptive step size and no randomness: the same configuration gives
bit-identical results.  The single run, the batch, the compiled loop (which
follows the same steps in numba) and the ROS plant node all step the plant
through :class:`PlantIntegrator`, so a lockstep ROS run reproduces an
offline one.

A continuous loop (``single.simulate(..., continuous=True)``) evaluates the
law afresh at every RK4 stage instead of holding it: the limit the sampled
loop tends to as dt goes to 0, for laws that are functions of the state alone
(``Controller.stateless``).  Its reference is sampled every half RK4 step
(:func:`stage_times`).
"""

import math
from typing import Callable

import numpy as np

from ..trajectories import ReferencePoint


class SimulationDiverged(RuntimeError):
    """The plant state became non-finite or left the admissible bounds."""

    @classmethod
    def non_finite_effort(cls, controller: str, t: float) -> 'SimulationDiverged':
        """Return the error of a controller whose effort is not finite at time t."""
        return cls(f'controller {controller} returned a non-finite effort at t = {t:.4f} s')


def rk4_step(derivative: Callable, t: float, x: np.ndarray, u: np.ndarray,
             h: float) -> np.ndarray:
    """Advance x (any leading batch shape) by one classical Runge-Kutta step with u held."""
    k1 = derivative(t, x, u)
    k2 = derivative(t + 0.5 * h, x + 0.5 * h * k1, u)
    k3 = derivative(t + 0.5 * h, x + 0.5 * h * k2, u)
    k4 = derivative(t + h, x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step_floats(derivative: Callable, t: float, x: list, u, h: float,
                    index: int = 0) -> list:
    """
    Do what :func:`rk4_step` does for one small system held in lists of floats.

    ``derivative(t, x, u)`` takes and returns sequences of floats; on a handful
    of numbers the stage sums cost less in Python floats than in numpy.  ``u``
    is the held input, or a function ``u(i, t, x)`` that evaluates it at each
    stage, i counting half steps from ``index`` (the continuous loop).
    """
    half = 0.5 * h
    held = not callable(u)
    k1 = derivative(t, x, u if held else u(index, t, x))
    x2 = [a + half * b for a, b in zip(x, k1)]
    k2 = derivative(t + half, x2, u if held else u(index + 1, t + half, x2))
    x3 = [a + half * b for a, b in zip(x, k2)]
    k3 = derivative(t + half, x3, u if held else u(index + 1, t + half, x3))
    x4 = [a + h * b for a, b in zip(x, k3)]
    k4 = derivative(t + h, x4, u if held else u(index + 2, t + h, x4))
    sixth = h / 6.0
    return [a + sixth * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]


def float_derivative(model) -> Callable:
    """Return ``model.derivative_floats`` if the model has one, else a wrapper of derivative."""
    if hasattr(model, 'derivative_floats'):
        return model.derivative_floats
    return lambda t, x, u: model.derivative(t, np.array(x), np.array(u)).tolist()


def stage_stride(substeps: int) -> int:
    """Return the rows of :func:`stage_times` a control period spans: one a half RK4 step."""
    return 2 * substeps


def stage_times(steps: int, dt: float, substeps: int) -> np.ndarray:
    """
    Return the instants a continuous loop evaluates its law at: every half RK4 step.

    Row ``stage_stride(substeps)`` k is period k's start, k dt exactly as the
    sampled loop has it.
    """
    stride = stage_stride(substeps)
    halves = np.arange(stride) * (dt / stride)
    starts = np.arange(steps + 1) * dt
    return np.add.outer(starts, halves).ravel()[:stride * steps + 1]


def saturate(effort: np.ndarray, limit) -> np.ndarray:
    """Clip every effort to +-limit, a number or one per input (cheaper than np.clip)."""
    return np.minimum(np.maximum(effort, -limit), limit)


def effort_limits(model, effort_limit: float):
    """
    Return the limit of each input: ``effort_limit``, or the model's rating where lower.

    A URDF arm's ratings are its joints' <limit effort> (``UrdfArm.effort_limits``);
    a plain number when no rating is below ``effort_limit``.
    """
    rated = getattr(model, 'effort_limits', None)
    if rated is None or not np.any(rated < effort_limit):
        return effort_limit
    return np.minimum(rated, effort_limit)


class PlantIntegrator:
    """
    The plant's state and clock, advanced one control period at a time.

    The state may hold a batch of members, shape (B, n): a member that
    diverges is retired (frozen at zero, with zero effort) instead of
    stopping the others; a single run raises :class:`SimulationDiverged`.
    """

    def __init__(self, model, dt: float, substeps: int, initial_state,
                 effort_limit: float, state_limit: float = np.inf):
        """Start at t = 0 from ``initial_state``."""
        self.model = model
        self.dt = dt
        self.substeps = substeps
        self.effort_limit = effort_limit
        self.state_limit = state_limit
        self.step_index = 0
        self.state = np.array(initial_state, dtype=float)
        batch = self.state.ndim > 1
        self._derivative = None if batch else float_derivative(model)
        self.retired = np.zeros(len(self.state), dtype=bool) if batch else None
        self.retired_at = np.full(len(self.state), np.nan) if batch else None

    @property
    def time(self) -> float:
        """Return the simulation time of the current state [s] (index times period)."""
        return self.step_index * self.dt

    @property
    def effort_limit(self) -> float:
        """Return the run's symmetric effort limit (each input is also held to its rating)."""
        return self._effort_limit

    @effort_limit.setter
    def effort_limit(self, value: float) -> None:
        self._effort_limit = value
        self.limits = effort_limits(self.model, value)  #: the limit of each input
        self._lowest = float(np.min(self.limits))

    def saturate(self, effort: np.ndarray) -> np.ndarray:
        """Clip each effort to its limit (``limits``)."""
        return saturate(effort, self.limits)

    def apply(self, effort: np.ndarray) -> np.ndarray:
        """Saturate ``effort``, hold it over one period and return it as applied."""
        if self.retired is None:
            efforts = effort.tolist()  # checks on a few floats cost less than numpy reductions
            if max(map(abs, efforts)) > self._lowest:
                effort = self.saturate(effort)
        else:
            effort = self.saturate(effort)
            effort[self.retired] = 0.0
        self.step(effort)
        return effort

    def step(self, effort, index: int = 0) -> np.ndarray:
        """
        Hold the (already validated) effort over one period; return the new state.

        ``effort`` may instead be a function ``effort(i, t, x)`` of one run,
        evaluated at every RK4 stage (i: the stage's half step, counted from
        ``index`` at the period's start; see :func:`stage_times`).
        """
        h = self.dt / self.substeps
        t0 = self.time
        if self._derivative is None:
            x = self.state
            for i in range(self.substeps):
                x = rk4_step(self.model.derivative, t0 + i * h, x, effort, h)
            if self.retired.any():
                x[self.retired] = 0.0  # frozen, as the compiled loop does not integrate them
            within = np.max(np.abs(x)) <= self.state_limit
        else:
            xs, us = self.state.tolist(), effort if callable(effort) else effort.tolist()
            for i in range(self.substeps):
                xs = rk4_step_floats(self._derivative, t0 + i * h, xs, us, h, index + 2 * i)
            x = np.array(xs)
            within = all(abs(v) <= self.state_limit for v in xs)
        self.step_index += 1
        self.state = x
        if not within:  # also taken for NaN, which fails every comparison
            if self.retired is None:
                self.check()
            else:
                self.retire(~np.all(np.abs(x) <= self.state_limit, axis=1), t0)
        return x

    def retire(self, members: np.ndarray, t: float) -> None:
        """Mark batch ``members`` diverged at time ``t`` and freeze them at zero."""
        new = members & ~self.retired
        self.retired_at[new] = t
        self.retired |= new
        self.state[new] = 0.0

    def check(self) -> None:
        """Raise SimulationDiverged when the state is non-finite or out of bounds."""
        x = self.state
        if np.max(np.abs(x)) <= self.state_limit:
            return
        if not np.all(np.isfinite(x)):
            raise SimulationDiverged(f'plant state became non-finite at t = {self.time:.4f} s')
        raise SimulationDiverged(
            f'plant state left |x| <= {self.state_limit:g} at t = {self.time:.4f} s: '
            f'{np.array2string(x, precision=3)}')


def closed_loop_step(controller, plant: PlantIntegrator, reference: ReferencePoint,
                     stages=None):
    """
    Close the loop for one control period: return (command, internals, applied effort).

    The controller computes the effort from the sampled state and the
    reference; the plant saturates it and holds it over the period.  A single
    run stops on a non-finite command; in a batch that member diverges.
    With ``stages`` (the run's references at :func:`stage_times`) the law is
    evaluated again at every RK4 stage (a continuous loop); what it gave at
    the period's start is returned.
    """
    command, internals = controller.update(plant.time, plant.state, reference)
    if plant.retired is None and not math.isfinite(sum(command.tolist())):
        raise SimulationDiverged.non_finite_effort(controller.name, plant.time)
    if stages is None:
        return command, internals, plant.apply(command)

    def effort(i, t, x):
        point = ReferencePoint(stages.position[i], stages.velocity[i], stages.acceleration[i])
        return plant.saturate(controller.update(t, np.array(x), point)[0]).tolist()
    applied = plant.saturate(command)
    plant.step(effort, stage_stride(plant.substeps) * plant.step_index)
    return command, internals, applied
