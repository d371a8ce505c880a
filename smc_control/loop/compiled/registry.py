"""
The plants and controllers that have a compiled form, and the one place their codes are read.

A model with a compiled form packs its parameters (``compiled_params``),
which :func:`derivative` unpacks for its equation functions (a URDF arm's
call Pinocchio through ``models.pinocchio_bridge``), with what they read of
the configuration evaluated once by :func:`terms`; a compilable
controller states its law once, as a module function that its numpy
``update`` calls too (``arm_smc.law``), and names its gains in the order the
law reads them (``GAINS``); a reference kind has :func:`reference`.
:func:`derivative` and :func:`law` turn a code into those calls; numba
compiles them as they are (``kernels``), so adding a compiled form touches
its own module and this one, not the loops.  An unknown
code raises in :func:`check`, which runs before every compiled loop; inside
the loop (where numba's threads cannot raise) it gives NaN, which stops a
single run and retires a batch member, never another model's or law's
numbers.  Plain Python: importing this module does not import numba.
"""

import math

import numpy as np

from ... import trajectories
from ...controllers import arm_backstepping, arm_smc, computed_torque, pendulum_smc, switching
from ...controllers.arm_backstepping import ArmBackstepping
from ...controllers.arm_smc import ArmSMC
from ...controllers.computed_torque import ComputedTorque
from ...controllers.pendulum_smc import PendulumSMC
from ...models import pendulum, two_link_arm, urdf_arm
from ...models.pendulum import InvertedPendulum
from ...models.two_link_arm import TwoLinkArm
from ...models.urdf_arm import UrdfArm

ARM, PENDULUM, URDF, UNLOADED_ARM = 0, 1, 2, 3
#: model classes with a compiled form, and their codes
MODELS = {TwoLinkArm: ARM, InvertedPendulum: PENDULUM, UrdfArm: URDF}
#: every code a loop runs a plant under (:func:`model_code`)
MODEL_CODES = (*MODELS.values(), UNLOADED_ARM)

ARM_SMC, COMPUTED_TORQUE, ARM_BACKSTEPPING, PENDULUM_SMC = 0, 1, 2, 3
#: controller classes with a compiled form, and their codes
LAWS = {ArmSMC: ARM_SMC, ComputedTorque: COMPUTED_TORQUE, ArmBackstepping: ARM_BACKSTEPPING,
        PendulumSMC: PENDULUM_SMC}

SINE, STEP = 0, 1
#: reference kinds (``trajectories.Trajectory.kind``) and their codes
REFERENCES = {'sine': SINE, 'step': STEP}


def check(model: int, law: int) -> None:
    """Raise ValueError unless ``model`` and ``law`` are codes of this registry."""
    if model not in MODEL_CODES:
        raise ValueError(f'no compiled model has code {model}')
    if law not in LAWS.values():
        raise ValueError(f'no compiled law has code {law}')


def model_code(model, params: np.ndarray) -> int:
    """
    Return the code a loop runs plant ``model`` under (params: its ``compiled_params`` rows).

    The arm runs as ``UNLOADED_ARM`` where no member has friction or a
    disturbance: the loop then carries no branch for terms that are off.
    """
    code = MODELS[type(model)]
    if code == ARM and not params[:, 6:9:2].any():  # friction's and disturbance's switches
        return UNLOADED_ARM
    return code


def reference(kind, t, p):
    """Give one joint's reference at t (p: its ``compiled_params`` row): q, dq and ddq."""
    if kind == SINE:
        return trajectories.sine(t, p[0], p[1], p[2], p[3], p[4], p[5], math.sin, math.cos)
    if kind == STEP:
        return trajectories.step(t, p[0], p[3], p[6]), 0.0, 0.0
    return math.nan, math.nan, math.nan


def terms(model, x):
    """
    Return what plant ``model``'s equations read of the configuration in x: four numbers.

    The models' ``configuration_terms`` (the pendulum's two padded with
    zeros): the loops evaluate them once a state and hand them to both the
    law's nominal model and the plant's derivative.  A URDF arm's are
    Pinocchio's own (zeros here).
    """
    if model == ARM or model == UNLOADED_ARM:
        return two_link_arm.configuration_terms(x[0], x[1], math.cos, math.sin)
    if model == PENDULUM:
        cos_angle, sin_angle = pendulum.configuration_terms(x[0], math.cos, math.sin)
        return cos_angle, sin_angle, 0.0, 0.0
    return 0.0, 0.0, 0.0, 0.0


def derivative(model, t, x, c, u, p, out):
    """Write dx/dt of plant ``model`` (p: a row of its ``compiled_params``; c: its terms)."""
    if model == UNLOADED_ARM:  # constants: the compiled branch has no friction or disturbance
        arm_derivative(t, x, c, u, p, (False, 0.0), (False, 0.0), out)
    elif model == ARM:
        arm_derivative(t, x, c, u, p, (p[6] != 0.0, p[7]), (p[8] != 0.0, p[9]), out)
    elif model == PENDULUM:
        out[0] = x[1]
        out[1] = pendulum.acceleration(t, (c[0], c[1]), x[1], u[0], (p[0], p[1], p[2], p[3]),
                                       p[4], p[5], math.sin)
    elif model == URDF:
        urdf_arm.accelerations_into(t, x, u, p, out)
    else:
        out[:] = math.nan


def arm_derivative(t, x, c, u, p, friction, disturbance, out):
    """Write dx/dt of the arm (p: its row, c: its terms; its loads as given) into out."""
    out[0], out[1] = x[2], x[3]
    out[2], out[3] = two_link_arm.accelerations(
        t, c, x[2], x[3], u[0], u[1], (p[0], p[1], p[2], p[3], p[4]), p[5], friction,
        disturbance, math.sin, np.sign)


def law(code, model, x, c, rp, rv, ra, row, g, named, nominal, state, dt, u, internals, out,
        acc, joint_gains):
    """
    Write the command of law ``code`` into u and its sliding variables into internals[out].

    ``nominal`` is a row of the ``compiled_params`` of the controller's model,
    a plant of code ``model``; c holds the :func:`terms` of x.
    The reference is row ``row`` of rp, rv and ra (indices, not row views: a
    view taken every period costs the compiled loop reference counting).
    g is one member's row of ``Plan.gains``: the ``named`` gains of the law,
    n values each (``GAINS`` order), then st_alpha and st_beta (n each), the
    boundary layer, the switching function's index and the index in ``GAINS``
    of its gain (``SWITCH_GAIN``); ``state`` holds the super-twisting
    integrators or the implicit_tde memories (NaN: none yet), carried on as
    ``SwitchingTerm`` does.
    The arm's laws give a joint acceleration each, which the nominal arm's
    inverse dynamics turn into torque (:func:`inverse_dynamics`).  ``acc`` and
    ``joint_gains`` are scratch.
    """
    n = rp.shape[1]
    layer, kind = g[(named + 2) * n], int(g[(named + 2) * n + 1])
    switch_gain = int(g[(named + 2) * n + 2])
    for i in range(n):
        for j in range(named):
            joint_gains[j] = g[j * n + i]
        switch = (switching.kind_in_use(kind, math.isnan(state[i])), layer, g[named * n + i],
                  state[i])
        if code == PENDULUM_SMC:
            constants = (nominal[0], nominal[1], nominal[2], nominal[3])
            f = pendulum.drift((c[0], c[1]), x[1], constants)
            b = pendulum.input_gain((c[0], c[1]), constants)
            u[0], s = pendulum_smc.law(x[0], x[1], rp[row, 0], rv[row, 0], ra[row, 0],
                                       joint_gains, switch, f, b)
        elif code == ARM_SMC:
            acc[i], s = arm_smc.law(x[i], x[n + i], rp[row, i], rv[row, i], ra[row, i],
                                    joint_gains, switch)
        elif code == COMPUTED_TORQUE:
            acc[i], s = computed_torque.law(x[i], x[n + i], rp[row, i], rv[row, i],
                                            ra[row, i], joint_gains, switch)
        elif code == ARM_BACKSTEPPING:
            acc[i], s = arm_backstepping.law(x[i], x[n + i], rp[row, i], rv[row, i],
                                             ra[row, i], joint_gains, switch)
        else:
            acc[i], s = math.nan, math.nan
        internals[out, i] = s
        if kind == switching.SUPER_TWISTING:
            state[i] = state[i] + dt * switching.integral_rate(s, g[(named + 1) * n + i])
        elif kind == switching.IMPLICIT_TDE:
            state[i] = switching.memory(switch, s, joint_gains[switch_gain])
    if code != PENDULUM_SMC:
        inverse_dynamics(model, x, c, acc, nominal, u)


def inverse_dynamics(model, x, c, acc, p, u):
    """Write into u the torque that gives the arm ``model`` (p: its row) accelerations acc."""
    if model == ARM or model == UNLOADED_ARM:  # H ddq + C dq + G for ddq = acc
        u[0], u[1] = two_link_arm.inverse_dynamics(
            c, x[2], x[3], acc[0], acc[1], (p[0], p[1], p[2], p[3], p[4]), p[5])
    elif model == URDF:
        urdf_arm.inverse_dynamics_into(x, acc, p, u)
    else:
        u[:] = math.nan


#: the equations numba compiles as they are, inlined where the dispatch above calls them
#: (their files' text keys its cache, with this file's), and the dispatch's own helpers
EQUATIONS = (arm_derivative, inverse_dynamics, two_link_arm.configuration_terms,
             two_link_arm.accelerations, two_link_arm.inverse_dynamics,
             pendulum.configuration_terms, pendulum.effective_length, pendulum.drift,
             pendulum.input_gain, pendulum.disturbance, pendulum.acceleration, switching.term,
             switching.kind_in_use, switching.memory, switching.integral_rate, arm_smc.law,
             computed_torque.law, arm_backstepping.law, pendulum_smc.law,
             urdf_arm.accelerations_into, urdf_arm.inverse_dynamics_into, trajectories.sine,
             trajectories.step)
#: the dispatch itself
DISPATCH = (reference, terms, derivative, law)
