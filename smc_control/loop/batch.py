"""
Many closed loops at once: one numpy operation steps every member of a batch.

Every model and controller of the core accepts leading batch dimensions, so
the batched loop is the single-run loop of ``single`` with states of
shape (B, n): member k may have its own plant parameters (a ``plant``
override set: masses, lengths, p-vector, friction, disturbance amplitude...)
and its own controller gains, while the reference is shared.  Where the plant
and the controller have a compiled form, ``compiled`` runs every member
through its loop instead, with the same results.  Member k gives
the same result as ``single.simulate`` with member k's settings (tests
check this to 1e-12).

Scalar gains of a batch are stored with shape (B, 1) and per-joint gains with
shape (B, n_joints), which broadcast against the controllers' signals; the
switching function, the network sizes and other structural settings are the
same for the whole batch.  A member whose state becomes non-finite, leaves
``state_limit`` or whose tracking error exceeds ``divergence_error`` is marked
diverged and frozen; the others go on.
"""

from typing import Callable, Optional, Sequence

import numpy as np

from . import compiled
from .plant import closed_loop_step, PlantIntegrator
from .results import BatchResult, envelope_part, Sums
from ..config import RunConfig


def _stack_plant(config: RunConfig, plants: Sequence[dict]) -> dict:
    """Merge per-member plant overrides into one parameter dict of arrays."""
    merged = dict(config.plant)
    names = sorted({name for plant in plants for name in plant})
    for name in names:
        declared = next(p for p in config.system.model_params if p.name == name)
        values = _validated(declared, [plant.get(name, config.plant[name]) for plant in plants])
        if declared.kind in ('bool', 'str'):
            if len(set(values)) > 1:
                raise ValueError(f'plant.{name} must be the same for the whole batch')
            merged[name] = values[0]
        elif declared.kind == 'float_list':
            merged[name] = np.array(values).T  # (length, B): one column per member
        else:
            merged[name] = np.array(values, dtype=float)
    return merged


def _validated(declared, values: list) -> list:
    """
    Return the members' values of one parameter, each validated by ``declared``.

    Floats are checked at once: all of them pass ``Param.validate`` where the
    least and the greatest do (a NaN among them makes both NaN, which fails).
    """
    if declared.kind == 'float' and all(type(value) is float for value in values):
        array = np.array(values)
        try:
            declared.validate(float(array.min()))
            declared.validate(float(array.max()))
            return values
        except ValueError:
            pass  # one by one below: the message names the first member's bad value
    return [declared.validate(value) for value in values]


def _batch_gains(controller, gains: Sequence[dict]) -> None:
    """Give the controller one value per member for every gain named in ``gains``."""
    declared = {p.name: p for p in controller.PARAMS}
    names = sorted({name for member in gains for name in member})
    for name in names:
        param = declared[name]
        if param.read_only or param.kind in ('bool', 'str', 'int'):
            raise ValueError(f'{controller.name}.{name} cannot vary within a batch')
        values = _validated(param, [member.get(name, controller.params[name]) for member in gains])
        array = np.array(values, dtype=float)
        controller.params[name] = array[:, None] if array.ndim == 1 else array


def simulate_batch(config: RunConfig, plants: Optional[Sequence[dict]] = None,
                   gains: Optional[Sequence[dict]] = None, duration: Optional[float] = None,
                   record: bool = False, metrics_from: float = 0.0,
                   divergence_error: float = 2.0, envelope_every: int = 0,
                   progress: Optional[Callable[[float], None]] = None,
                   serial: bool = False) -> BatchResult:
    """
    Simulate B members of ``config``: member k uses plants[k] and gains[k] overrides.

    Metrics (per member): RMSE and ITAE per joint over t >= ``metrics_from``,
    peak effort and chattering index (total variation of u per second) per input,
    by the definitions of ``analysis.metrics`` (trapezoid rule over the samples),
    so that they equal what ``analyze`` gives for the same run.  A member runs
    compiled where its model and controller have a compiled form (``compiled``),
    in numba's threads unless ``serial``.
    """
    plants = list(plants or [])
    gains = list(gains or [])
    size = max(len(plants), len(gains), 1)
    plants = plants or [{}] * size
    gains = gains or [{}] * size
    if len(plants) != size or len(gains) != size:
        raise ValueError('plants and gains must have one entry per member')
    duration = config.run['duration'] if duration is None else duration
    system = config.system
    model = system.build_model(_stack_plant(config, plants))  # the controller keeps the nominal
    controller = config.build_controller()
    _batch_gains(controller, gains)
    trajectory = config.trajectory()
    plant = PlantIntegrator(model, config.dt, config.run['substeps'],
                            np.tile(np.array(config.run['initial_state'], dtype=float),
                                    (size, 1)),
                            config.run['effort_limit'], config.run['state_limit'])
    steps = int(round(duration * config.run['rate']))
    time = np.arange(steps) * config.dt
    plan = compiled.plan(model, controller, members=size, steps=steps)
    if plan is None:
        sums = _numpy_loop(controller, plant, trajectory, steps, system.n_inputs, metrics_from,
                           divergence_error, envelope_every, record, progress)
    else:
        first = next((k for k in range(steps) if k * config.dt >= metrics_from), steps)
        sums = compiled.run_batch(plan, plant, trajectory.sample(time), steps, system.n_inputs,
                                  first, divergence_error, envelope_every, record, serial,
                                  progress)
    controller.close()
    counted = sums.counted
    span = max(counted - 1, 1) * config.dt
    diverged, diverged_at = plant.retired, plant.retired_at
    if counted > 1:  # as analysis.metrics: sqrt(1/T integral e^2), integral of (t - t0)|e|
        rmse = np.sqrt((sums.squared - 0.5 * (sums.first_sq + sums.last_sq)) / (counted - 1))
        itae = sums.itae - 0.5 * sums.last_weighted * config.dt
    else:
        rmse, itae = np.sqrt(sums.squared / max(counted, 1)), sums.itae
    peak = sums.peak
    chattering = sums.variation / span
    for array in (rmse, itae, peak, chattering):
        array[diverged] = np.nan
    return BatchResult(time, rmse, itae, peak, chattering, diverged, diverged_at,
                       sums.states, sums.efforts,
                       np.array(sums.envelope) if envelope_every else None,
                       np.array(sums.envelope_time) if envelope_every else None)


def _numpy_loop(controller, plant, trajectory, steps, n_inputs, metrics_from,
                divergence_error, envelope_every, record, progress) -> Sums:
    """Run the batch in numpy, one step of every member at a time; return its sums."""
    size, n_states = plant.state.shape
    n_joints = len(trajectory(0.0).position)
    squared = np.zeros((size, n_joints))
    itae = np.zeros((size, n_joints))
    peak = np.zeros((size, n_inputs))
    variation = np.zeros((size, n_inputs))
    previous = None
    counted = 0
    t_first = None
    first_sq = last_sq = last_weighted = None
    states = np.empty((steps, size, n_states)) if record else None
    efforts = np.empty((steps, size, n_inputs)) if record else None
    envelope, envelope_time = [], []
    report_every = max(1, steps // 100)
    with np.errstate(all='ignore'):
        for k in range(steps):
            t = plant.time
            reference = trajectory(t)
            x = plant.state
            error = reference.position - x[:, :n_joints]
            if envelope_every and k % envelope_every == 0:
                envelope.append(envelope_part(error, ~plant.retired))
                envelope_time.append(t)
            _, _, effort = closed_loop_step(controller, plant, reference)
            if record:
                states[k], efforts[k] = x, effort
            if t >= metrics_from:
                # sums of the samples; the trapezoid rule of ``analysis.metrics`` takes
                # half of the first and last ones off at the end
                t_first = t if t_first is None else t_first
                last_sq = error ** 2
                last_weighted = (t - t_first) * np.abs(error)
                first_sq = last_sq if first_sq is None else first_sq
                squared += last_sq
                itae += last_weighted * plant.dt
                peak = np.maximum(peak, np.abs(effort))
                if previous is not None:
                    variation += np.abs(effort - previous)
                previous = effort
                counted += 1
            plant.retire(np.any(np.abs(error) > divergence_error, axis=1), t)
            if progress and (k + 1) % report_every == 0:
                progress((k + 1) / steps)
    return Sums(squared, itae, first_sq, last_sq, last_weighted, peak, variation, counted,
                states, efforts, envelope, envelope_time)


def member_config(config: RunConfig, plant: dict, gains: dict) -> RunConfig:
    """Return the single-run configuration equal to one batch member."""
    from ..config import build
    base = build(config.system.name, config.controller, documents=[config.as_params_file()],
                 overrides={f'{config.controller}.{k}': v for k, v in gains.items()})
    return base.with_true_plant(plant)
