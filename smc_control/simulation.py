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
from typing import Callable, Optional, Tuple

import numpy as np

from .config import RunConfig


class SimulationDiverged(RuntimeError):
    """The plant state became non-finite or left the admissible bounds."""


def rk4_step(derivative: Callable, t: float, x: np.ndarray, u: np.ndarray,
             h: float) -> np.ndarray:
    """Advance x by one classical Runge-Kutta step of size h with u held."""
    if x.ndim == 1:  # one small system: the stage sums are cheaper in Python floats
        xs = x.tolist()
        k1 = derivative(t, x, u).tolist()
        k2 = derivative(t + 0.5 * h, np.array([a + 0.5 * h * b for a, b in zip(xs, k1)]),
                        u).tolist()
        k3 = derivative(t + 0.5 * h, np.array([a + 0.5 * h * b for a, b in zip(xs, k2)]),
                        u).tolist()
        k4 = derivative(t + h, np.array([a + h * b for a, b in zip(xs, k3)]), u).tolist()
        sixth = h / 6.0
        return np.array([a + sixth * (b + 2.0 * c + 2.0 * d + e)
                         for a, b, c, d, e in zip(xs, k1, k2, k3, k4)])
    k1 = derivative(t, x, u)
    k2 = derivative(t + 0.5 * h, x + 0.5 * h * k1, u)
    k3 = derivative(t + 0.5 * h, x + 0.5 * h * k2, u)
    k4 = derivative(t + h, x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def saturate(effort: np.ndarray, limit: float) -> np.ndarray:
    """Clip every effort to +-limit (cheaper than np.clip on small arrays)."""
    return np.minimum(np.maximum(effort, -limit), limit)


class PlantIntegrator:
    """The plant's state and clock, advanced one control period at a time."""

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

    @property
    def time(self) -> float:
        """Return the simulation time of the current state [s] (index times period)."""
        return self.step_index * self.dt

    def saturate(self, effort: np.ndarray) -> np.ndarray:
        """Clip the effort to +-effort_limit."""
        return saturate(effort, self.effort_limit)

    def step(self, effort: np.ndarray) -> np.ndarray:
        """Hold the (already validated) effort over one period; return the new state."""
        h = self.dt / self.substeps
        t0 = self.time
        x = self.state
        for i in range(self.substeps):
            x = rk4_step(self.model.derivative, t0 + i * h, x, effort, h)
        self.step_index += 1
        self.state = x
        self.check()
        return x

    def check(self) -> None:
        """Raise SimulationDiverged when the state is non-finite or out of bounds."""
        x = self.state
        largest = np.max(np.abs(x))
        if largest <= self.state_limit:  # also False for NaN: the common case costs one test
            return
        if not np.all(np.isfinite(x)):
            raise SimulationDiverged(f'plant state became non-finite at t = {self.time:.4f} s')
        raise SimulationDiverged(
            f'plant state left |x| <= {self.state_limit:g} at t = {self.time:.4f} s: '
            f'{np.array2string(x, precision=3)}')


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


def simulate(config: RunConfig, duration: Optional[float] = None,
             progress: Optional[Callable[[float], None]] = None) -> SimulationResult:
    """Run the closed loop of ``config`` for ``duration`` seconds of simulated time."""
    duration = config.run['duration'] if duration is None else duration
    system = config.system
    plant = PlantIntegrator(system.build_model(config.simulated_plant()), config.dt,
                            config.run['substeps'],
                            config.run['initial_state'], config.run['effort_limit'],
                            config.run['state_limit'])
    controller = config.build_controller()
    trajectory = config.trajectory()
    steps = int(round(duration * config.run['rate']))
    n_states, n_inputs = plant.state.size, system.n_inputs
    n_joints = n_states // 2
    labels = tuple(controller.labels)
    time = np.arange(steps) * config.dt
    state = np.empty((steps, n_states))
    command = np.empty((steps, n_inputs))
    effort = np.empty((steps, n_inputs))
    refs = np.empty((3, steps, n_joints))
    internals = np.empty((steps, len(labels)))
    report_every = max(1, steps // 100)
    for k in range(steps):
        t = plant.time
        reference = trajectory(t)
        raw, values = controller.update(t, plant.state, reference)
        state[k] = plant.state
        command[k] = raw
        refs[:, k] = reference.position, reference.velocity, reference.acceleration
        internals[k] = [values[label] for label in labels]
        if not np.isfinite(np.sum(raw)):
            raise SimulationDiverged(f'controller {config.controller} returned a non-finite '
                                     f'effort at t = {t:.4f} s')
        effort[k] = plant.saturate(raw)
        plant.step(effort[k])
        if progress and (k + 1) % report_every == 0:
            progress((k + 1) / steps)
    return SimulationResult(config, time, state, command, effort, refs[0], refs[1], refs[2],
                            internals, labels)
