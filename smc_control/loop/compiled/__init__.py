"""
The compiled closed loop: which runs it takes, and their arrays as it reads them.

``single.simulate`` and ``batch.simulate_batch`` hand a run here when its
plant model and controller have a compiled form (``registry.MODELS`` and
``registry.LAWS``: the thesis arm and any URDF arm under SMC, computed
torque and backstepping, the pendulum under SMC); everything else runs the
numpy loop.  A URDF arm reaches Pinocchio through ``models.pinocchio_bridge``
(where it cannot be built, URDF runs take the numpy loop).
The compiled loops (``kernels``, numba) call the models' and controllers' own
functions (``registry.EQUATIONS``), the ones their numpy methods call, so each
law is stated once, and they give the numpy loop's results bit for bit (tests
check it); a single run's reference is sampled compiled too (:func:`sample`).
tanh switching stays in numpy: numpy's SIMD tanh differs from the C library's
in the last bit.

Loading numba costs a process about a second, so by default (``auto``) a run
takes the compiled loop only where the numpy loop would take longer than
that, or where numba is loaded already: the results are the same either way.
``SMC_CONTROL_COMPILED=1`` sends every run with a compiled form to it, ``0``
every run to the numpy loop.  This module does not import numba: the
ROS nodes never need it.
"""

from dataclasses import dataclass
import math
import os
import sys
import threading
from typing import Optional

import numpy as np

from . import registry
from .registry import LAWS, MODELS, REFERENCES
from ..plant import SimulationDiverged
from ..results import envelope_part, Sums
from ...controllers import switching
from ...controllers.base import SlidingModeController
from ...trajectories import ReferencePoint


#: what loading numba and the cached loops costs a process that has not loaded them [s]
STARTUP = 1.5
#: what the numpy loop spends per control period, and per member and period [s]
#: (``bench/kernel.py`` measures both loops)
NUMPY_PERIOD, NUMPY_MEMBER_PERIOD = 6e-5, 2e-6


def mode() -> str:
    """Return ``SMC_CONTROL_COMPILED``: '1' always compiled, '0' never, else 'auto'."""
    value = os.environ.get('SMC_CONTROL_COMPILED', 'auto')
    return value if value in ('0', '1') else 'auto'


def worth_it(steps: int, members: int = 1) -> bool:
    """Return whether the compiled loop ends first, numba's start-up included."""
    if 'numba' in sys.modules:
        return True
    return steps * (NUMPY_PERIOD + members * NUMPY_MEMBER_PERIOD) > STARTUP


@dataclass
class Plan:
    """A run as the compiled loop takes it: codes and packed parameters."""

    model: int
    law: int
    #: how many named gains the law reads (``GAINS``)
    named: int
    #: the simulated plant, one row per member
    plant: np.ndarray
    #: the controller's nominal model, one row per member
    nominal: np.ndarray
    #: the controller's gains, one row per member
    gains: np.ndarray
    #: the switching term's state (super-twisting integrators, implicit_tde memories), one
    #: row per member
    state: np.ndarray


def plan(plant_model, controller, members: int = 1, steps: Optional[int] = None) -> Optional[Plan]:
    """
    Return the compiled plan of a run, or None where it takes the numpy loop.

    A run takes the numpy loop where it has no compiled form, and in ``auto``
    :func:`mode` where ``steps`` periods of it are not :func:`worth_it`.
    """
    chosen = mode()
    law = LAWS.get(vars(type(controller)).get('law_of', type(controller)))
    if chosen == '0' or type(plant_model) not in MODELS or law is None:
        return None
    if chosen == 'auto' and steps is not None and not worth_it(steps, members):
        return None
    if type(controller.model) is not type(plant_model):
        return None
    if controller.params.get('switching') == 'tanh':
        return None  # numpy's tanh (SIMD) and libm's differ in the last bit: bags would change
    names, params, n = controller.GAINS, controller.params, plant_model.n_joints
    values = [params[name] for name in names]
    if isinstance(controller, SlidingModeController):
        values += [params['st_alpha'], params['st_beta'], switching.layer(params, controller.dt),
                   switching.KINDS.index(params['switching']), names.index(controller.SWITCH_GAIN)]
    else:  # no switching term: the same layout
        values += [0.0, 0.0, 0.0, switching.SIGN, 0.0]
    gains = np.empty((members, (len(names) + 2) * n + 3))
    first = 0
    for value, width in zip(values, [n] * (len(names) + 2) + [1, 1, 1]):
        gains[:, first:first + width] = value  # a batch's (B, 1) or (B, n), or one for all
        first += width
    # the switching term's state: implicit_tde's memory starts as none (NaN), the rest at 0
    memory = params.get('switching') == 'implicit_tde'
    plant, nominal = (model.compiled_params(members) for model in (plant_model, controller.model))
    if plant is None or nominal is None:  # a form the model cannot give here
        return None
    return Plan(registry.model_code(plant_model, plant), law, len(names), _rows(plant, members),
                _rows(nominal, members), gains,
                np.full((members, n), math.nan if memory else 0.0))


def _rows(params: np.ndarray, members: int) -> np.ndarray:
    """Return a model's compiled params as one C-ordered row per member."""
    rows = np.empty((members, params.shape[1]))
    rows[:] = params
    return rows


def _work(rows, *widths) -> np.ndarray:
    """Return the compiled loops' scratch: ``rows`` rows (a shape) as wide as the widest need."""
    return np.empty((rows if isinstance(rows, tuple) else (rows,)) + (max(widths + (1,)),))


def _limits(plant, n_inputs: int) -> np.ndarray:
    """Return the plant's limit of each input (``PlantIntegrator.limits``) as an array."""
    return np.array(np.broadcast_to(plant.limits, (n_inputs,)), dtype=float)


def _blocks(steps: int, progress):
    """Yield (first, last) periods: the whole run, or a hundredth at a time with progress."""
    size = steps if progress is None else max(1, steps // 100)
    for first in range(0, steps, size):
        yield first, min(first + size, steps)


def sample(trajectory, times: np.ndarray) -> ReferencePoint:
    """
    Sample ``trajectory`` at ``times`` as its ``sample`` does, in compiled code.

    The same formula (``trajectories.sine``) with the C library's sin and cos
    for numpy's: the same numbers (a test checks it) in less time.
    """
    from . import kernels
    kernels.announce(kernels.run)  # compiled with the single-run loop, in one process
    refs = ReferencePoint(*(np.empty((times.size, trajectory.amplitude.size)) for _ in range(3)))
    kernels.sample(REFERENCES[trajectory.kind], trajectory.compiled_params(), times, *refs)
    return refs


def run(plan: Plan, plant, refs, steps: int, arrays, name: str, progress=None,
        stride: int = 1):
    """
    Run one closed loop compiled, filling ``arrays`` (state, command, effort, internals).

    ``plant`` is the run's ``PlantIntegrator`` (its state and step index
    advance); raises ``SimulationDiverged`` as the numpy loop does.  ``stride``
    2 ``substeps`` runs the continuous loop on references at ``plant.stage_times``.
    """
    from . import kernels
    registry.check(plan.model, plan.law)
    kernels.announce(kernels.run)
    x = plant.state.copy()
    _, command, _, internals = arrays
    work = _work(kernels.WORK_ROWS, x.size, command.shape[1], refs[0].shape[1], plan.named,
                 internals.shape[1])
    limits = _limits(plant, command.shape[1])
    for first, last in _blocks(steps, progress):
        status, k = kernels.run(plan.model, plan.law, plan.named, first, last, x, plan.state[0],
                                plan.plant[0], plan.nominal[0], plan.gains[0], *refs, plant.dt,
                                plant.substeps, limits, plant.state_limit, *arrays, stride, work)
        if status == 1:
            raise SimulationDiverged.non_finite_effort(name, k * plant.dt)
        plant.state, plant.step_index = x.copy(), k + (status == 2)
        if status == 2:
            plant.check()
        if progress:
            progress(last / steps)


#: numba's default thread pool (workqueue) runs one parallel loop at a time: threads that
#: share a process (a Dask worker's) take turns
_PARALLEL_LOOP = threading.Lock()


def run_batch(plan: Plan, plant, refs, steps: int, n_inputs: int, metrics_first: int,
              divergence_error: float, envelope_every: int, record: bool,
              serial: bool = False, progress=None):
    """
    Run a batch compiled on ``plant`` (a batch ``PlantIntegrator``, retiring its members).

    The members run on all of numba's threads, or on one when ``serial``.
    Periods from ``metrics_first`` on count; return the batch's ``batch.Sums``.
    """
    import numba
    from . import kernels
    registry.check(plan.model, plan.law)
    kernels.announce(kernels.run_batch)
    members, n_states = plant.state.shape
    n_joints = refs[0].shape[1]
    sums = np.zeros((members, 7, max(n_joints, n_inputs)))  # the layout kernels.run_batch fills
    samples = -(-steps // envelope_every) if envelope_every else 0
    envelope = np.zeros((samples, members, n_joints))
    running = np.zeros((samples, members), dtype=bool)
    states = np.empty((steps, members, n_states) if record else (0, 0, n_states))
    efforts = np.empty((steps, members, n_inputs) if record else (0, 0, n_inputs))
    previous = np.zeros((members, n_inputs))
    work = _work((members, kernels.WORK_ROWS + 1), n_states, n_inputs, n_joints, plan.named)
    limits = _limits(plant, n_inputs)
    x = plant.state.copy()
    with _PARALLEL_LOOP:
        numba.set_num_threads(1 if serial else numba.config.NUMBA_NUM_THREADS)
        for first, last in _blocks(steps, progress):
            kernels.run_batch(plan.model, plan.law, plan.named, first, last, x, plan.state,
                              plan.plant, plan.nominal, plan.gains, *refs, plant.dt,
                              plant.substeps, limits, plant.state_limit,
                              metrics_first, divergence_error, envelope_every, plant.retired,
                              plant.retired_at, sums, previous, envelope, running, record,
                              states, efforts, work)
            if progress:
                progress(last / steps)
    plant.state, plant.step_index = x, steps
    counted = max(steps - metrics_first, 0)
    rows = [sums[:, i, :n_joints] if counted or i < 2 else None for i in range(5)]
    times = [k * plant.dt for k in range(0, steps, envelope_every)] if envelope_every else []
    return Sums(*rows, sums[:, 5, :n_inputs], sums[:, 6, :n_inputs], counted,
                states if record else None, efforts if record else None,
                envelope_part(envelope, running), times)
