"""
Controller node: one controller of the numpy core between /joint_states and its commands.

Subscribes ``/joint_states`` and ``/reference``, pairs them by stamp, calls the
controller once per state and publishes ``/<name>/joint_commands`` (the effort
of each actuated joint, stamped with the state it answers:
``contract.joint_commands_topic``) and ``/<name>/state`` (the internals,
labelled in layout.dim).  Gains are
parameters, validated on every change; structural ones are read-only.

A managed node (``rclpy.lifecycle``): configured at start, it is inactive until
the plant activates it (``nodes.managed``; ``-p autostart:=true`` for a plant
that does not manage its controllers).  Inactive, it holds the last reference points
undecoded and answers nothing, and its law does not adapt (``base.in_loop``);
activated, it answers every state published after that.  A transition
request the node cannot take is answered ``success: false``.
Run alone with ``controller --ros-args -p system:=arm -p type:=rbf_smc``
(the node is named after its type unless remapped).
"""

import collections
import sys

import numpy as np
from rcl_interfaces.msg import ParameterEvent
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from . import wire
from .barrier import wait_to_reach_recorder
from .endpoints import publisher, subscription
from .process import probed, spin_nodes
from .ros_params import declare_plant, DeclaredParams, honour_sim_time, ros_value
from .. import config as run_config
from ..bag import contract, fixed
from ..outputs import OutputError, WriteFailed
from ..parameters import Param
from ..systems import get_system, SYSTEMS
from ..trajectories import ReferencePoint, Trajectory


#: states and references kept while waiting for their partner (older ones are dropped)
MAX_PENDING = 1000
#: raw reference points an inactive controller holds: the reference runs ahead of the state,
#: so an activated controller has the points of the states to come
HELD = 64
AUTOSTART = Param('autostart', False, 'activate at start, for a plant that does not manage '
                  'its controllers (the plants of this package activate the one in the loop)',
                  read_only=True)


class ControllerNode(LifecycleNode):
    """Wrap one controller as a node."""

    def __init__(self, system_name: str, controller: str, node_name: str = None,
                 **node_kwargs):
        """Declare parameters, build the controller, create the endpoints."""
        system = get_system(system_name)
        super().__init__(node_name or controller, **node_kwargs)
        honour_sim_time(self)
        self.declared = DeclaredParams(self)
        shared = [p for p in run_config.run_params(system) if p.name in run_config.SHARED_RUN_KEYS]
        rate = self.declared.declare(shared)['rate']
        process = self.declared.declare([run_config.THREAD_PRIORITY, AUTOSTART])
        self.thread_priority = process['thread_priority']
        system, plant = declare_plant(self.declared, system)
        cls = system.controller_class(controller)
        self.system = system
        reference = self.declared.declare(system.reference_params, prefix='reference.')
        gains = self.declared.declare(cls.PARAMS, on_change=self._on_gain)
        self.controller = system.build_controller(controller, plant, 1.0 / rate, gains,
                                                  Trajectory(reference))
        self.controller.in_loop = False  # inactive: it answers nothing and does not adapt
        self.names = list(system.joint_names)
        self.states = {}
        self.references = {}
        self.last_done = -1
        #: the last answer: (stamp, command bytes, internals bytes or None), sent again when
        #: the plant sends that state again
        self.answer = None
        self._held_references = collections.deque(maxlen=HELD)
        self.state_wire = fixed.joint_states(self.names)
        self.reference_wire = fixed.reference(self.names)
        self.command_wire = fixed.joint_commands(system.actuated_joints)
        labels = self.controller.labels
        self.internals_wire = fixed.float_array(len(labels), labels)
        self.rejects = wire.Rejects(self.get_logger())
        name = self.get_name()
        self.commands_pub = publisher(self, JointState, contract.joint_commands_topic(name))
        self.state_pub = publisher(self, Float64MultiArray, contract.state_topic(name))
        self.applied_pub = publisher(self, ParameterEvent,
                                     contract.applied_parameters_topic(name))
        #: gains changed since the last state computed: announced with the next one
        self.changed = []
        subscription(self, JointState, contract.JOINT_STATES, self._on_state, raw=True)
        subscription(self, JointTrajectory, contract.REFERENCE, self._on_reference, raw=True)
        self._guard_transitions()
        self.trigger_configure()
        if process['autostart']:
            self.trigger_activate()

    def _guard_transitions(self):
        """
        Answer a transition request this state has no transition for with ``success: false``.

        rclpy's lifecycle service raises for a transition id that is invalid
        in the current state, which would end the node's spin: any node on the
        domain can send one.
        """
        service = self._service_change_state
        stock = service.callback

        def guarded(request, response):
            try:
                return stock(request, response)
            except Exception as error:  # rclpy's RCLError and whatever else a request causes
                self.rejects('change_state', f'transition {request.transition.id} '
                             f'{request.transition.label!r} refused: {error}')
                response.success = False
                return response
        service.callback = guarded

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Join the loop: answer, and adapt, from the next state on; reach the recorder first."""
        wait_to_reach_recorder(self, (self.commands_pub, self.state_pub))
        self.controller.in_loop = True
        self._wake()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Leave the loop: hold messages, answer nothing, stop adapting."""
        self.controller.in_loop = False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """Leave the loop for good (finalized, or cleaned up): answer nothing more."""
        self.controller.in_loop = False
        return TransitionCallbackReturn.SUCCESS

    on_cleanup = on_error = on_shutdown

    def destroy_node(self):
        """End the controller's run (it may save learned weights), then destroy the node."""
        try:
            self.controller.close()
        except (OSError, ValueError, OutputError, WriteFailed) as error:
            self.get_logger().error(f'{self.get_name()}: {error}')
        super().destroy_node()

    def _on_gain(self, name, value):
        self.controller.set_param(name, value)
        self.changed.append(Parameter(name, value=ros_value(value)).to_parameter_msg())

    def _announce_changes(self, t_ns: int) -> None:
        """Say which gains the state stamped ``t_ns`` is the first to be computed with."""
        event = ParameterEvent(node=self.get_fully_qualified_name(),
                               changed_parameters=self.changed)
        event.stamp.sec, event.stamp.nanosec = contract.split_ns(t_ns)
        self.applied_pub.publish(event)
        self.changed = []

    def _in_our_order(self, names, *arrays):
        """Return ``arrays`` (one value per joint in ``names``) in our joint order."""
        names = list(names)
        order = [names.index(n) for n in self.names]
        return [np.asarray(a, dtype=float)[order] for a in arrays]

    @staticmethod
    def _keep(table, t_ns, value):
        table[t_ns] = value
        if len(table) > MAX_PENDING:  # a partner that never comes must not fill memory
            del table[next(iter(table))]

    def _on_state(self, data):
        if not self.controller.in_loop:  # inactive: no state published before the
            return                       # activation is ever answered (``_wake``)
        self._take_state(data)
        self._compute()

    def _on_reference(self, data):
        if not self.controller.in_loop:  # held undecoded, for the states to come
            self._held_references.append(data)
            return
        self._take_reference(data)
        self._compute()

    def _wake(self):
        """
        Take the held references; answer only the states that arrive from now on.

        The plant activates a controller before it publishes the state of the
        swap's step, so a state published while it was inactive is answered
        already or never needed (and a plant started again counts from zero).
        """
        for data in self._held_references:
            self._take_reference(data)
        self._held_references.clear()
        self.states.clear()
        self.last_done = -1

    def _take_state(self, data):
        """Decode and check a JointState; keep it for its reference."""
        fast = self.state_wire.decode(data)  # our plant's layout; anything else the slow way
        if fast is not None:
            t_ns, (position, velocity, _) = fast
            names = self.names
        else:
            msg = wire.deserialize(data, JointState)
            if msg is None:
                return self.rejects(contract.JOINT_STATES, 'not a JointState')
            t_ns, names = contract.stamp_ns(msg.header.stamp), msg.name
            position, velocity = msg.position, msg.velocity
        problem = (contract.joint_state_problem(names, position, velocity)
                   or contract.same_joints_problem(names, self.names))
        if problem:
            return self.rejects(contract.JOINT_STATES, problem)
        if fast is not None:
            state = np.array(position + velocity)
        else:
            state = np.concatenate(self._in_our_order(names, position, velocity))
        self._keep(self.states, t_ns, state)

    def _take_reference(self, data):
        """Decode and check a reference point; keep it for its state."""
        fast = self.reference_wire.decode(data)
        if fast is not None:
            t_ns, arrays = fast
            names = self.names
        else:
            msg = wire.deserialize(data, JointTrajectory)
            if msg is None or not msg.points:
                return self.rejects(contract.REFERENCE, 'not a JointTrajectory with a point')
            point = msg.points[0]
            t_ns, names = contract.stamp_ns(msg.header.stamp), msg.joint_names
            arrays = (point.positions, point.velocities, point.accelerations)
        problem = (contract.reference_problem(names, *arrays)
                   or contract.same_joints_problem(names, self.names))
        if problem:
            return self.rejects(contract.REFERENCE, problem)
        if fast is not None:
            point = ReferencePoint(*(np.array(a) for a in arrays))
        else:
            point = ReferencePoint(*self._in_our_order(names, *arrays))
        self._keep(self.references, t_ns, point)

    def _compute(self):
        ready = [t for t in sorted(self.states.keys() & self.references.keys())
                 if t > self.last_done]
        if not ready and self.answer and self.answer[0] in self.states:
            # the plant sent again a state this node answered: the answer was lost (a flood
            # can push it out of a reader's queue); the same answer, the law not run twice
            for sender, data in zip((self.commands_pub, self.state_pub), self.answer[1:]):
                if data is not None:
                    sender.publish(data)
        for t_ns in ready:
            if self.changed:
                self._announce_changes(t_ns)
            x = self.states[t_ns]
            effort, internals = self.controller.update(contract.seconds(t_ns), x,
                                                       self.references[t_ns])
            command = self.command_wire.encode(t_ns, effort.tolist())
            self.commands_pub.publish(command)
            state = None
            if self.state_pub.get_subscription_count() > 0:  # a publish costs a step's worth
                state = self.internals_wire.encode(
                    None, [float(internals[label]) for label in self.controller.labels])
                self.state_pub.publish(state)
            self.last_done, self.answer = t_ns, (t_ns, command, state)
        for table in (self.states, self.references):
            for t_ns in [t for t in table if t <= self.last_done]:
                del table[t_ns]


def controller_main(args=None) -> int:
    """Run the ``controller`` executable: one controller node of ``system`` and ``type``."""
    argv = sys.argv if args is None else args

    def build(_):
        with probed((
                Param('system', 'arm', 'system: ' + ', '.join(SYSTEMS), choices=tuple(SYSTEMS)),
                Param('type', 'smc', 'controller type'))) as probe:
            return [ControllerNode(probe['system'], probe['type'])]
    return spin_nodes(argv, build)


main = controller_main
