"""
The compiled closed loop: which runs it takes, and their arrays as it reads them.

``simulation.simulate`` and ``batch.simulate_batch`` hand a run here when
its plant model and controller have a compiled form (:data:`MODELS`,
:data:`LAWS`: the thesis arm under SMC, computed torque and backstepping, the
pendulum under SMC); everything else runs the numpy loop.  The compiled loops
(``loops``, numba) call the models' and controllers' own equation functions
(:data:`EQUATIONS`), the ones their numpy methods call, so the equations have
one source, and they give the numpy loop's results bit for bit (tests check
it).  tanh switching stays in numpy: numpy's SIMD tanh differs from the C
library's in the last bit.  ``SMC_CONTROL_COMPILED=0`` in the environment
sends every run to the numpy loop.  This module does not import numba: the
ROS nodes never need it.
"""

from dataclasses import dataclass
import os
import threading
from typing import Optional

import numpy as np

from ..controllers import arm_backstepping, arm_smc, computed_torque, pendulum_smc, switching
from ..controllers.arm_backstepping import ArmBackstepping
from ..controllers.arm_smc import ArmSMC
from ..controllers.base import SlidingModeController
from ..controllers.computed_torque import ComputedTorque
from ..controllers.pendulum_smc import PendulumSMC
from ..models import pendulum, two_link_arm
from ..models.pendulum import InvertedPendulum
from ..models.two_link_arm import TwoLinkArm

# the codes ``loops`` dispatches on
ARM, PENDULUM = 0, 1
ARM_SMC, COMPUTED_TORQUE, ARM_BACKSTEPPING, PENDULUM_SMC = 0, 1, 2, 3
#: model classes with a compiled form, and their codes
MODELS = {TwoLinkArm: ARM, InvertedPendulum: PENDULUM}
#: controller classes with a compiled form: their codes and the gains the loop reads, in
#: order (each one value per joint), then for sliding mode laws the switching settings
#: (st_alpha and st_beta per joint, boundary_layer, the index of the switching function)
LAWS = {
    ArmSMC: (ARM_SMC, ('lambda', 'k')),
    ComputedTorque: (COMPUTED_TORQUE, ('kp', 'kd')),
    ArmBackstepping: (ARM_BACKSTEPPING, ('c1', 'c2', 'eta')),
    PendulumSMC: (PENDULUM_SMC, ('c1', 'c2', 'eta', 'gain_offset')),
}

#: the models' and controllers' equation functions the loops call: numba compiles them as
#: they are, and their files' text keys its cache
EQUATIONS = (two_link_arm.accelerations, two_link_arm.inverse_dynamics, switching.term,
             switching.integral_rate, arm_smc.sliding_variable, arm_smc.acceleration,
             computed_torque.outer_loop, computed_torque.filtered_error,
             arm_backstepping.sliding_variable, arm_backstepping.acceleration,
             pendulum.effective_length, pendulum.drift, pendulum.input_gain, pendulum.disturbance,
             pendulum.acceleration, pendulum_smc.sliding_variable, pendulum_smc.force)


def enabled() -> bool:
    """Return whether runs may take the compiled loop (``SMC_CONTROL_COMPILED`` is not 0)."""
    return os.environ.get('SMC_CONTROL_COMPILED', '1') != '0'


@dataclass
class Plan:
    """A run as the compiled loop takes it: codes and packed parameters."""

    model: int
    law: int
    #: the simulated plant, one row per member
    plant: np.ndarray
    #: the controller's nominal model
    nominal: np.ndarray
    #: the controller's gains, one row per member
    gains: np.ndarray
    #: the controller's state (super-twisting integrators), one row per member
    state: np.ndarray


def plan(plant_model, controller, members: int = 1) -> Optional[Plan]:
    """Return the compiled plan of a run, or None where it has no compiled form."""
    if not enabled() or type(plant_model) not in MODELS or type(controller) not in LAWS:
        return None
    if type(controller.model) is not type(plant_model):
        return None
    if controller.params.get('switching') == 'tanh':
        return None  # numpy's tanh (SIMD) and libm's differ in the last bit: bags would change
    law, names = LAWS[type(controller)]
    n = plant_model.n_joints
    columns = [_per_member(controller.params[name], members, n) for name in names]
    if isinstance(controller, SlidingModeController):
        params = controller.params
        columns += [_per_member(params['st_alpha'], members, n),
                    _per_member(params['st_beta'], members, n),
                    _per_member(params['boundary_layer'], members, 1),
                    np.full((members, 1), float(switching.KINDS.index(params['switching'])))]
    plant = plant_model.compiled_params()
    return Plan(MODELS[type(plant_model)], law,
                np.array(np.broadcast_to(plant, (members, plant.shape[1])), order='C'),
                controller.model.compiled_params()[0], np.array(np.hstack(columns), order='C'),
                np.zeros((members, n)))


def _per_member(value, members: int, width: int) -> np.ndarray:
    """Return a gain as (members, width): a batch's (B, 1) or (B, n), or one value or list."""
    array = np.asarray(value, dtype=float)
    if array.ndim < 2:  # the same for every member
        array = array.reshape(1, -1)
    return np.array(np.broadcast_to(array, (members, width)))


def _blocks(steps: int, progress):
    """Yield (first, last) periods: the whole run, or a hundredth at a time with progress."""
    size = steps if progress is None else max(1, steps // 100)
    for first in range(0, steps, size):
        yield first, min(first + size, steps)


def run(plan: Plan, plant, refs, steps: int, arrays, name: str, progress=None):
    """
    Run one closed loop compiled, filling ``arrays`` (state, command, effort, internals).

    ``plant`` is the run's ``PlantIntegrator`` (its state and step index
    advance); raises ``SimulationDiverged`` as the numpy loop does.
    """
    from . import loops
    from ..simulation import SimulationDiverged
    x = plant.state.copy()
    for first, last in _blocks(steps, progress):
        status, k = loops.run(plan.model, plan.law, first, last, x, plan.state[0],
                              plan.plant[0], plan.nominal, plan.gains[0], *refs, plant.dt,
                              plant.substeps, plant.effort_limit, plant.state_limit, *arrays)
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
    from . import loops
    from ..batch import envelope_part, Sums
    members, n_states = plant.state.shape
    n_joints = refs[0].shape[1]
    sums = np.zeros((members, 7, max(n_joints, n_inputs)))  # the layout loops.run_batch fills
    samples = -(-steps // envelope_every) if envelope_every else 0
    envelope = np.zeros((samples, members, n_joints))
    running = np.zeros((samples, members), dtype=bool)
    states = np.empty((steps, members, n_states) if record else (0, 0, n_states))
    efforts = np.empty((steps, members, n_inputs) if record else (0, 0, n_inputs))
    previous = np.zeros((members, n_inputs))
    x = plant.state.copy()
    with _PARALLEL_LOOP:
        numba.set_num_threads(1 if serial else numba.config.NUMBA_NUM_THREADS)
        for first, last in _blocks(steps, progress):
            loops.run_batch(plan.model, plan.law, first, last, x, plan.state, plan.plant,
                            plan.nominal, plan.gains, *refs, plant.dt, plant.substeps,
                            plant.effort_limit, plant.state_limit, metrics_first,
                            divergence_error, envelope_every, plant.retired, plant.retired_at,
                            sums, previous, envelope, running, record, states, efforts)
            if progress:
                progress(last / steps)
    plant.state, plant.step_index = x, steps
    counted = max(steps - metrics_first, 0)
    rows = [sums[:, i, :n_joints] if counted or i < 2 else None for i in range(5)]
    times = [k * plant.dt for k in range(0, steps, envelope_every)] if envelope_every else []
    return Sums(*rows, sums[:, 5, :n_inputs], sums[:, 6, :n_inputs], counted,
                states if record else None, efforts if record else None,
                envelope_part(envelope, running), times)
