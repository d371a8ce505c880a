"""
Offline closed-loop simulation: fixed-step RK4 with the control held over each period.

Each control period dt = 1 / rate starts with the controller computing the
effort from the sampled state and the reference at that instant; the effort
is saturated at ``effort_limit`` and held constant (zero-order hold) while
``substeps`` classical Runge-Kutta steps advance the plant by dt.  No
adaptive step size and no randomness: the same configuration gives
bit-identical results, and the ROS plant node steps the same
:class:`PlantIntegrator`, so a lockstep ROS run reproduces an offline one.
"""

from dataclasses import dataclass
import math
import os
import shutil
from typing import Callable, Optional, Tuple

import numpy as np

from . import compiled
from .config import RunConfig
from .trajectories import ReferencePoint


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


def rk4_step_floats(derivative: Callable, t: float, x: list, u: list, h: float) -> list:
    """
    Do what :func:`rk4_step` does for one small system held in lists of floats.

    ``derivative(t, x, u)`` takes and returns sequences of floats; on a handful
    of numbers the stage sums cost less in Python floats than in numpy.
    """
    half = 0.5 * h
    k1 = derivative(t, x, u)
    k2 = derivative(t + half, [a + half * b for a, b in zip(x, k1)], u)
    k3 = derivative(t + half, [a + half * b for a, b in zip(x, k2)], u)
    k4 = derivative(t + h, [a + h * b for a, b in zip(x, k3)], u)
    sixth = h / 6.0
    return [a + sixth * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]


def float_derivative(model) -> Callable:
    """Return ``model.derivative_floats`` if the model has one, else a wrapper of derivative."""
    if hasattr(model, 'derivative_floats'):
        return model.derivative_floats
    return lambda t, x, u: model.derivative(t, np.array(x), np.array(u)).tolist()


def saturate(effort: np.ndarray, limit: float) -> np.ndarray:
    """Clip every effort to +-limit (cheaper than np.clip on small arrays)."""
    return np.minimum(np.maximum(effort, -limit), limit)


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

    def saturate(self, effort: np.ndarray) -> np.ndarray:
        """Clip the effort to +-effort_limit."""
        return saturate(effort, self.effort_limit)

    def apply(self, effort: np.ndarray) -> np.ndarray:
        """Saturate ``effort``, hold it over one period and return it as applied."""
        if self.retired is None:
            efforts = effort.tolist()  # checks on a few floats cost less than numpy reductions
            if max(map(abs, efforts)) > self.effort_limit:
                effort = self.saturate(effort)
        else:
            effort = self.saturate(effort)
            effort[self.retired] = 0.0
        self.step(effort)
        return effort

    def step(self, effort: np.ndarray) -> np.ndarray:
        """Hold the (already validated) effort over one period; return the new state."""
        h = self.dt / self.substeps
        t0 = self.time
        if self._derivative is None:
            x = self.state
            for i in range(self.substeps):
                x = rk4_step(self.model.derivative, t0 + i * h, x, effort, h)
            within = np.max(np.abs(x)) <= self.state_limit
        else:
            xs, us = self.state.tolist(), effort.tolist()
            for i in range(self.substeps):
                xs = rk4_step_floats(self._derivative, t0 + i * h, xs, us, h)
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


def closed_loop_step(controller, plant: PlantIntegrator, reference: ReferencePoint):
    """
    Close the loop for one control period: return (command, internals, applied effort).

    The controller computes the effort from the sampled state and the
    reference; the plant saturates it and holds it over the period.  A single
    run stops on a non-finite command; in a batch that member diverges.
    """
    command, internals = controller.update(plant.time, plant.state, reference)
    if plant.retired is None and not math.isfinite(sum(command.tolist())):
        raise SimulationDiverged.non_finite_effort(controller.name, plant.time)
    return command, internals, plant.apply(command)


@dataclass
class SimulationResult:
    """Sampled signals of one run, one row per control step."""

    config: RunConfig
    time: np.ndarray
    state: np.ndarray
    command: np.ndarray
    effort: np.ndarray
    ref_position: np.ndarray
    ref_velocity: np.ndarray
    ref_acceleration: np.ndarray
    internals: np.ndarray
    labels: Tuple[str, ...]

    @property
    def n_joints(self) -> int:
        """Return the number of joints (positions in the state)."""
        return self.ref_position.shape[1]

    def position(self) -> np.ndarray:
        """Joint positions, shape (N, n_joints)."""
        return self.state[:, :self.n_joints]

    def velocity(self) -> np.ndarray:
        """Joint velocities, shape (N, n_joints)."""
        return self.state[:, self.n_joints:]


def _steps(config: RunConfig, duration: Optional[float]) -> int:
    duration = config.run['duration'] if duration is None else duration
    return int(round(duration * config.run['rate']))


def _available_memory() -> int:
    """Return the memory this process may still take [bytes] (MemAvailable, else free RAM)."""
    try:
        with open('/proc/meminfo') as meminfo:
            for line in meminfo:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf('SC_AVPHYS_PAGES') * os.sysconf('SC_PAGE_SIZE')


def check_affordable(config: RunConfig, bag: Optional[str] = None,
                     duration: Optional[float] = None) -> None:
    """
    Raise ValueError (one line) unless a run of ``config`` fits this machine.

    A run needs at least one control period, its arrays (one row of
    :class:`SimulationResult` per step) in memory, and, when recorded, room for
    its bag on the destination's file system (sized from one step's messages).
    """
    steps = _steps(config, duration)
    seconds = steps * config.dt
    if steps < 1:
        raise ValueError(f'a run needs at least one control period ({config.dt:g} s); '
                         'duration 0 (until stopped) is for the ROS nodes')
    n_states = len(config.run['initial_state'])
    n_inputs = config.system.n_inputs
    n_joints = len(config.system.joint_names)
    labels = tuple(config.build_controller().labels)
    # time, state, command, effort, three reference arrays, internals: float64 each
    row = 8 * (1 + n_states + 2 * n_inputs + 3 * n_joints + len(labels))
    need, have = steps * row, _available_memory()
    if need > have // 2:
        raise ValueError(f'a {seconds:g} s run at {config.run["rate"]:g} Hz ({steps} steps) '
                         f'needs {need / 2**30:.3g} GiB of memory; '
                         f'{have / 2**30:.3g} GiB are available')
    if bag:
        from .bag import writer
        per_step = writer.bytes_per_step(config, labels)
        parent = os.path.dirname(os.path.abspath(bag))
        free = shutil.disk_usage(parent).free if os.path.isdir(parent) else None
        if free is not None and steps * per_step > free:
            raise ValueError(f'the bag of a {seconds:g} s run needs about '
                             f'{steps * per_step / 2**30:.3g} GiB; {parent} has '
                             f'{free / 2**30:.3g} GiB free')


def simulate(config: RunConfig, duration: Optional[float] = None,
             progress: Optional[Callable[[float], None]] = None) -> SimulationResult:
    """Run the closed loop of ``config`` for ``duration`` seconds of simulated time."""
    system = config.system
    plant = PlantIntegrator(system.build_model(config.simulated_plant()), config.dt,
                            config.run['substeps'],
                            config.run['initial_state'], config.run['effort_limit'],
                            config.run['state_limit'])
    controller = config.build_controller()
    trajectory = config.trajectory()
    steps = _steps(config, duration)
    n_states, n_inputs = plant.state.size, system.n_inputs
    labels = tuple(controller.labels)
    time = np.arange(steps) * config.dt
    state = np.empty((steps, n_states))
    command = np.empty((steps, n_inputs))
    effort = np.empty((steps, n_inputs))
    refs = trajectory.sample(time)  # the reference depends on time alone
    internals = np.empty((steps, len(labels)))
    plan = compiled.plan(plant.model, controller)
    if plan is not None:
        compiled.run(plan, plant, refs, steps, (state, command, effort, internals),
                     controller.name, progress)
    else:
        report_every = max(1, steps // 100)
        for k in range(steps):
            reference = ReferencePoint(refs.position[k], refs.velocity[k],
                                       refs.acceleration[k])
            state[k] = plant.state
            command[k], values, effort[k] = closed_loop_step(controller, plant, reference)
            internals[k] = [values[label] for label in labels]
            if progress and (k + 1) % report_every == 0:
                progress((k + 1) / steps)
    controller.close()
    return SimulationResult(config, time, state, command, effort, *refs, internals, labels)
