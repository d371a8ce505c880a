"""
The three systems of the thesis, each with its model, reference, controllers and defaults.

A :class:`System` ties a plant model to the controllers that drive it and to
the scenario defaults the thesis states (chapter 5): which plant variant,
reference and initial state each controller is shown with.  Everything here is
plain numpy; the simulator, the CLI and the ROS nodes all look systems up here.
"""

from dataclasses import dataclass, field, replace
import math
from typing import Callable, Dict, Optional, Tuple

from . import trajectories
from .controllers.arm_backstepping import ArmBackstepping
from .controllers.arm_rbf_smc import ArmRBFSMC
from .controllers.arm_smc import ArmSMC
from .controllers.base import Passive
from .controllers.cartpole_smc import CartPoleRBFSMC, CartPoleSMC
from .controllers.computed_torque import ComputedTorque
from .controllers.pendulum_rbf import PendulumRBF
from .controllers.pendulum_smc import PendulumSMC
from .descriptions import generate
from .models import cartpole, pendulum, two_link_arm, urdf_arm
from .parameters import Param


@dataclass(frozen=True)
class System:
    """A plant with its controllers and the defaults of its thesis scenarios."""

    name: str
    model_class: type
    model_params: Tuple[Param, ...]
    reference_params: Tuple[Param, ...]
    initial_state: Tuple[float, ...]
    n_inputs: int
    controllers: Dict[str, type]
    #: the plant node's executable and node name (setup.py reads it from this file)
    executable: str
    #: per controller: overrides of 'plant', 'reference' and 'initial_state' defaults
    scenarios: Dict[str, dict] = field(default_factory=dict)
    effort_limit: float = 500.0
    #: unit of each joint's position (state order) and of every effort
    joint_units: Tuple[str, ...] = ()
    effort_unit: str = 'N m'
    #: what each input is, in command order (default: a torque per joint)
    input_labels: Tuple[str, ...] = ()
    #: plant parameters a robustness study perturbs (a dict: per value of plant.model)
    perturbed: object = ()
    #: joint names in state order (the model class's, unless a description gives them)
    joints: Tuple[str, ...] = ()
    #: the URDF text of a resolved plant dict, published on /robot_description
    urdf: Optional[Callable[[dict], str]] = None
    #: for a family of plants (URDF arms): the system for a resolved plant dict
    specialize_for: Optional[Callable[['System', dict], 'System']] = None

    def specialize(self, plant: dict) -> 'System':
        """Return the system that simulates ``plant`` (itself unless it is a family)."""
        return self if self.specialize_for is None else self.specialize_for(self, plant)

    @property
    def node_name(self) -> str:
        """Name of the plant-simulator node and its executable (and its params-file section)."""
        return self.executable

    @property
    def actuated_joints(self) -> Tuple[str, ...]:
        """Name the joint each input acts on, in command order: the first ``n_inputs``."""
        return tuple(self.joint_names[:self.n_inputs])

    @property
    def inputs(self) -> Tuple[str, ...]:
        """Name each input, in command order: ``input_labels`` or 'torque <joint>'."""
        return self.input_labels or tuple(f'torque {joint}' for joint in self.actuated_joints)

    @property
    def units(self) -> Dict[str, str]:
        """Return {joint: unit of its position}."""
        return dict(zip(self.joint_names, self.joint_units))

    @property
    def joint_names(self) -> Tuple[str, ...]:
        """Joint names in state order."""
        return self.joints or self.model_class.joint_names

    def build_model(self, plant_params: dict, nominal: bool = False):
        """Return the plant model (``nominal`` drops friction and disturbance)."""
        return self.model_class.from_params(plant_params, nominal=nominal)

    def description(self, plant_params: dict) -> Tuple[Optional[str], str]:
        """
        Return (the URDF of ``plant_params``, '') or (None, why there is none).

        A p-vector arm need not be realizable as links: such a run has no drawing,
        no /robot_description and no /tf, live or in its bag.
        """
        if self.urdf is None:
            return None, f'the {self.name} system has no URDF'
        try:
            return self.urdf(plant_params), ''
        except ValueError as error:
            return None, str(error)

    def controller_class(self, name: str) -> type:
        """Return the controller class registered as ``name``, or raise ValueError."""
        if name not in self.controllers:
            raise ValueError(f'unknown controller {name!r} for {self.name}; valid: '
                             f'{", ".join(self.controllers)}')
        return self.controllers[name]

    def build_controller(self, name: str, plant_params: dict, dt: float, params: dict,
                         trajectory) -> object:
        """Instantiate a controller with the nominal model of this plant."""
        cls = self.controller_class(name)
        model = self.build_model(plant_params, nominal=True)
        if cls is Passive:
            return Passive(model, dt, params, trajectory, n_inputs=self.n_inputs)
        return cls(model, dt, params, trajectory)


#: the controllers of an arm of any number of joints (declared for two)
ARM_CONTROLLERS = {'smc': ArmSMC, 'rbf_smc': ArmRBFSMC, 'computed_torque': ComputedTorque,
                   'backstepping': ArmBackstepping, 'none': Passive}

ARM = System(
    name='arm', model_class=two_link_arm.TwoLinkArm, model_params=two_link_arm.PARAMS,
    reference_params=trajectories.ARM_PARAMS, initial_state=(0.0, 0.0, 0.0, 0.0), n_inputs=2,
    controllers=ARM_CONTROLLERS, executable='arm_sim',
    scenarios={
        # Thesis 5.1.2: the RBF controller is shown on Liu's arm (3.81 to 3.85).
        'rbf_smc': {'plant': {'model': 'p_vector', 'friction': True, 'disturbance': True}},
    },
    effort_limit=1000.0, joint_units=('rad', 'rad'), urdf=generate.arm,
    perturbed={'point_mass': ('m1', 'm2', 'l1', 'l2', 'friction_coeff', 'disturbance_amplitude'),
               'p_vector': ('p', 'friction_coeff', 'disturbance_amplitude')})

PENDULUM = System(
    name='pendulum', model_class=pendulum.InvertedPendulum, model_params=pendulum.PARAMS,
    reference_params=trajectories.params_for(1, (0.1,), (math.pi,), (0.0,), (0.0,)),
    initial_state=(-math.pi / 60.0, 0.0), n_inputs=1,
    controllers={'smc': PendulumSMC, 'rbf_smc': PendulumRBF, 'none': Passive},
    executable='pendulum_sim',
    scenarios={
        # Thesis 4.4: desired 0.1 sin t from [pi/60, 0].
        'rbf_smc': {'reference': {'omega': (1.0,)}, 'initial_state': (math.pi / 60.0, 0.0)},
    },
    joint_units=('rad',), effort_unit='N', input_labels=('cart force',),
    urdf=generate.pendulum,
    perturbed=('mc', 'm', 'l', 'disturbance_amplitude'))

CARTPOLE = System(
    name='cartpole', model_class=cartpole.CartPole, model_params=cartpole.PARAMS,
    reference_params=trajectories.params_for(2, (0.5, 0.0), (0.0, 0.0), (0.0, 0.0),
                                             (0.0, 0.0), kind='step'),
    initial_state=(0.0, 0.0, 0.0, 0.0), n_inputs=1,
    controllers={'smc': CartPoleSMC, 'rbf_smc': CartPoleRBFSMC, 'none': Passive},
    executable='cartpole_sim',
    effort_limit=100.0, joint_units=('m', 'rad'), effort_unit='N', input_labels=('cart force',),
    urdf=generate.cartpole,
    perturbed=('M', 'm', 'l', 'I', 'b'))


def _for_description(system: System, plant: dict) -> System:
    """
    Return the URDF system for ``plant['urdf']``: its joints, one input per joint.

    The reference defaults extend thesis 3.55 to n joints (``trajectories.arm_params``).
    """
    description = urdf_arm.load(plant['urdf'])
    n = description.n_joints
    units = tuple('m' if kind == 'prismatic' else 'rad' for kind in description.joint_kinds)
    efforts = {'m': 'N', 'rad': 'N m'}
    return replace(
        system, joints=description.joint_names, n_inputs=n, joint_units=units,
        effort_unit=efforts[units[0]] if len(set(units)) == 1 else system.effort_unit,
        input_labels=tuple(f'{"force" if unit == "m" else "torque"} {joint}'
                           for joint, unit in zip(description.joint_names, units)),
        initial_state=(0.0,) * (2 * n),
        reference_params=trajectories.arm_params(n),
        controllers={name: cls if cls is Passive else cls.for_joints(n)
                     for name, cls in ARM_CONTROLLERS.items()})


URDF = System(
    name='urdf', model_class=urdf_arm.UrdfArm, model_params=urdf_arm.PARAMS,
    reference_params=trajectories.ARM_PARAMS, initial_state=(0.0,) * 4, n_inputs=2,
    controllers=ARM_CONTROLLERS, effort_limit=1000.0, joints=('joint1', 'joint2'),
    joint_units=('rad', 'rad'), effort_unit='N m (revolute) or N (prismatic)',
    perturbed=('mass_scale', 'friction_coeff', 'disturbance_amplitude'),
    executable='robot_sim', urdf=lambda plant: urdf_arm.load(plant['urdf']).text,
    specialize_for=_for_description)

SYSTEMS = {s.name: s for s in (ARM, PENDULUM, CARTPOLE, URDF)}


def get_system(name: str) -> System:
    """Return the system called ``name``, or raise ValueError listing the valid ones."""
    if name not in SYSTEMS:
        raise ValueError(f'unknown system {name!r}; valid: {", ".join(SYSTEMS)}')
    return SYSTEMS[name]
