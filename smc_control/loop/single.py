"""
One offline closed-loop run: the loop of ``plant`` over a whole reference.

Where the plant and the controller have a compiled form the run takes the
compiled loop (``compiled``), with the same results bit for bit; otherwise
the numpy loop below steps :func:`plant.closed_loop_step`.  Either loop runs
sampled (the law held over each period) or continuous (the law evaluated at
every RK4 stage: see ``plant``).
"""

from functools import partial
from typing import Callable, Optional

import numpy as np

from . import compiled
from .plant import closed_loop_step, PlantIntegrator, stage_stride, stage_times
from .results import SimulationResult
from ..config import RunConfig
from ..trajectories import ReferencePoint


def check_continuous(controller) -> None:
    """Raise ValueError, in one line, unless ``controller`` can run in a continuous loop."""
    if not controller.stateless():
        raise ValueError(f'a continuous loop evaluates the law at every RK4 stage: '
                         f'{controller.name} with switching '
                         f'{controller.params.get("switching", "none")} keeps a state between '
                         'periods (only laws of the state alone run continuously)')


def integrator(config: RunConfig) -> PlantIntegrator:
    """Return the integrator of ``config``'s simulated plant, at its initial state."""
    return PlantIntegrator(config.system.build_model(config.simulated_plant()), config.dt,
                           config.run['substeps'], config.run['initial_state'],
                           config.run['effort_limit'], config.run['state_limit'])


def steps_of(config: RunConfig, duration: Optional[float]) -> int:
    duration = config.run['duration'] if duration is None else duration
    return int(round(duration * config.run['rate']))


def simulate(config: RunConfig, duration: Optional[float] = None,
             progress: Optional[Callable[[float], None]] = None,
             continuous: bool = False) -> SimulationResult:
    """
    Run the closed loop of ``config`` for ``duration`` seconds of simulated time.

    ``continuous`` evaluates the law at every RK4 stage instead of once a
    period; it needs a law of the state alone (``Controller.stateless``).
    """
    system = config.system
    plant = integrator(config)
    controller = config.build_controller()
    if continuous:
        check_continuous(controller)
    trajectory = config.trajectory()
    steps = steps_of(config, duration)
    n_states, n_inputs = plant.state.size, system.n_inputs
    labels = tuple(controller.labels)
    time = np.arange(steps) * config.dt
    state = np.empty((steps, n_states))
    command = np.empty((steps, n_inputs))
    effort = np.empty((steps, n_inputs))
    # the reference depends on time alone; a continuous loop's at every half RK4 step
    stride = stage_stride(plant.substeps) if continuous else 1
    plan = compiled.plan(plant.model, controller, steps=steps * stride)
    sample = trajectory.sample if plan is None else partial(compiled.sample, trajectory)
    stages = sample(stage_times(steps, config.dt, plant.substeps)) if continuous else None
    refs = ReferencePoint(*(a[::stride][:steps] for a in stages)) if continuous \
        else sample(time)
    internals = np.empty((steps, len(labels)))
    if plan is not None:
        compiled.run(plan, plant, stages if continuous else refs, steps,
                     (state, command, effort, internals), controller.name, progress, stride)
    else:
        report_every = max(1, steps // 100)
        for k in range(steps):
            reference = ReferencePoint(refs.position[k], refs.velocity[k],
                                       refs.acceleration[k])
            state[k] = plant.state
            command[k], values, effort[k] = closed_loop_step(controller, plant, reference,
                                                             stages)
            internals[k] = [values[label] for label in labels]
            if progress and (k + 1) % report_every == 0:
                progress((k + 1) / steps)
    controller.close()
    return SimulationResult(config, time, state, command, effort, *refs, internals, labels,
                            continuous)


def simulate_schedule(config: RunConfig, schedule, duration: Optional[float] = None,
                      progress: Optional[Callable[[float], None]] = None) -> SimulationResult:
    """
    Run ``config``'s loop with the swaps and gain changes of a recorded ROS run.

    ``schedule``: (step, controller, gains) events: from that step ``controller`` is
    the one in the loop, after ``gains`` ({controller: {name: value}}, maybe empty) are
    set, before the step's state is answered, as the plant node and the package's
    controllers apply them.  Each controller is one instance for the whole run: one
    swapped out keeps its state (weights, memories) until it is swapped in again, as an
    inactive controller node does.  The numpy loop: the compiled one has no swaps.
    """
    plant = integrator(config)
    controllers = {}

    def instance(name):
        if name not in controllers:
            controllers[name] = config.build_controller(name)
        return controllers[name]
    steps = steps_of(config, duration)
    time = np.arange(steps) * config.dt
    refs = config.trajectory().sample(time)
    state = np.empty((steps, plant.state.size))
    command = np.empty((steps, config.system.n_inputs))
    effort = np.empty_like(command)
    events = sorted(schedule, key=lambda event: event[0])
    active, stretches, upcoming = config.controller, [], 0
    report_every = max(1, steps // 100)
    for k in range(steps):
        while upcoming < len(events) and events[upcoming][0] <= k:
            _, active, gains = events[upcoming]
            for target, values in gains.items():
                for name, value in values.items():
                    instance(target).set_param(name, value)
            upcoming += 1
        controller = instance(active)
        if not stretches or stretches[-1][1] != active:
            stretches.append((k, active, tuple(controller.labels), []))
        reference = ReferencePoint(refs.position[k], refs.velocity[k], refs.acceleration[k])
        state[k] = plant.state
        command[k], values, effort[k] = closed_loop_step(controller, plant, reference)
        stretches[-1][3].append([values[label] for label in controller.labels])
        if progress and (k + 1) % report_every == 0:
            progress((k + 1) / steps)
    for controller in controllers.values():
        controller.close()
    segments = tuple((start, name, labels, np.array(rows).reshape(len(rows), len(labels)))
                     for start, name, labels, rows in stretches)
    first = segments[0] if segments else (0, active, (), np.empty((0, 0)))
    return SimulationResult(config, time, state, command, effort, *refs, first[3], first[2],
                            segments=segments)
