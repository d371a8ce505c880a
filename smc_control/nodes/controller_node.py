"""
Controller node: one controller of the numpy core between /joint_states and its commands.

Subscribes ``/joint_states`` and ``/reference``, pairs them by stamp, calls the
controller once per state and publishes ``/<name>/commands`` (the effort, in
joint order: the ros2_control forward_command_controller convention) and
``/<name>/state`` (the internals, labelled in layout.dim).  Gains are
parameters, validated on every change; structural ones are read-only.
A controller out of the loop whose internals nobody records is dormant: it
holds the last messages undecoded and answers nothing, which keeps a
one-process ``arm_sim`` at its rate; swapped in (or recorded) it answers from
the newest state at once.
Run alone with ``controller --ros-args -p system:=arm -p type:=rbf_smc``
(the node is named after its type unless remapped).
"""

import collections
import sys
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from . import wire
from .endpoints import LATCHED_QOS, publisher, subscription
from .process import probe_params, spin_nodes
from .ros_params import declare_plant, DeclaredParams, honour_sim_time
from .. import config as run_config
from ..bag import contract, fixed
from ..outputs import OutputError, WriteFailed
from ..parameters import Param
from ..systems import get_system, SYSTEMS
from ..trajectories import ReferencePoint, Trajectory


#: seconds a controller waits for the plant to announce the active controller
ANNOUNCE_WAIT = 1.0
#: states and references kept while waiting for their partner (older ones are dropped)
MAX_PENDING = 1000
#: wall seconds between checks of whether the controller's internals are recorded
RECORDED_CHECK_PERIOD = 0.25
#: raw messages a dormant controller holds per topic (the reference runs ahead of the state)
HELD = 64


class ControllerNode(Node):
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
        self.thread_priority = self.declared.declare(
            [run_config.THREAD_PRIORITY])['thread_priority']
        system, plant = declare_plant(self.declared, system)
        cls = system.controller_class(controller)
        self.system = system
        reference = self.declared.declare(system.reference_params, prefix='reference.')
        gains = self.declared.declare(cls.PARAMS, on_change=self._on_gain)
        self.controller = system.build_controller(controller, plant, 1.0 / rate, gains,
                                                  Trajectory(reference))
        # Whether this controller is in the loop decides whether it adapts, so it computes
        # nothing until the plant's latched active_controller says; a plant that never
        # announces one (not ours) is assumed to use this controller after ANNOUNCE_WAIT.
        self.controller.in_loop = False
        self.announced = False
        self.first_state_at = None
        self.names = list(system.joint_names)
        self.states = {}
        self.references = {}
        self.last_done = -1
        #: the last answer: (stamp, command bytes, internals bytes or None), sent again when
        #: the plant sends that state again
        self.answer = None
        self._recorded_checked, self._recorded_now = -1.0, True
        self._held_states = collections.deque(maxlen=HELD)
        self._held_references = collections.deque(maxlen=HELD)
        self.state_wire = fixed.joint_states(self.names)
        self.reference_wire = fixed.reference(self.names)
        self.command_wire = fixed.float_array(system.n_inputs)
        labels = self.controller.labels
        self.internals_wire = fixed.float_array(len(labels), labels)
        self.rejects = wire.Rejects(self.get_logger())
        name = self.get_name()
        self.commands_pub = publisher(self, Float64MultiArray, contract.commands_topic(name))
        self.state_pub = publisher(self, Float64MultiArray, contract.state_topic(name))
        subscription(self, String, contract.active_controller_topic(system.node_name),
                     self._on_active, LATCHED_QOS, raw=True)  # first: served first
        subscription(self, JointState, contract.JOINT_STATES, self._on_state, raw=True)
        subscription(self, JointTrajectory, contract.REFERENCE, self._on_reference, raw=True)

    def destroy_node(self):
        """End the controller's run (it may save learned weights), then destroy the node."""
        try:
            self.controller.close()
        except (OSError, ValueError, OutputError, WriteFailed) as error:
            self.get_logger().error(f'{self.get_name()}: {error}')
        super().destroy_node()

    def _recorded(self) -> bool:
        """Whether someone records this controller (subscribes to its internals)."""
        now = time.monotonic()
        if now - self._recorded_checked > RECORDED_CHECK_PERIOD:  # a graph query per message
            self._recorded_checked = now                         # costs a step's worth
            self._recorded_now = self.state_pub.get_subscription_count() > 0
        return self._recorded_now

    def _on_active(self, data):
        msg = wire.deserialize(data, String)
        if msg is None:
            return self.rejects(contract.active_controller_topic(self.system.node_name),
                                'not a String')
        self.controller.in_loop = msg.data == self.get_name()
        self.announced = True
        if not self._dormant():  # swapped in: take what was held and answer at once
            self._compute()

    def _on_gain(self, name, value):
        self.controller.set_param(name, value)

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
        self._receive(data, self._held_states, self._take_state)

    def _on_reference(self, data):
        self._receive(data, self._held_references, self._take_reference)

    def _receive(self, data, held, take):
        """Hold ``data`` while dormant; else take it and answer what is complete."""
        if self._dormant():
            held.append(data)
            return
        take(data)
        self._compute()

    def _dormant(self) -> bool:
        """
        Say whether this controller is out of the loop and unrecorded: nobody uses it now.

        Then it holds the last raw messages instead of decoding and answering
        each (its laws pause out of the loop anyway, ``base.in_loop``).  When it
        is not, it first takes what it held (:meth:`_wake`).
        """
        dormant = self.announced and not self.controller.in_loop and not self._recorded()
        if not dormant and (self._held_states or self._held_references):
            self._wake()
        return dormant

    def _wake(self):
        """Take the held messages; answer from the newest complete pair on."""
        for data in self._held_references:
            self._take_reference(data)
        for data in self._held_states:
            self._take_state(data)
        self._held_states.clear()
        self._held_references.clear()
        ready = sorted(self.states.keys() & self.references.keys())
        if ready:  # what is older than the newest pair would only be answered late
            self.last_done = max(self.last_done, ready[-1] - 1)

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
        if not self.announced:
            now = time.monotonic()
            self.first_state_at = self.first_state_at or (now if self.states else None)
            if self.first_state_at is None or now - self.first_state_at < ANNOUNCE_WAIT:
                return
            self.get_logger().info('no active controller announced; assuming this one')
            self.announced, self.controller.in_loop = True, True
        ready = [t for t in sorted(self.states.keys() & self.references.keys())
                 if t > self.last_done]
        if not ready and self.answer and self.answer[0] in self.states:
            # the plant sent again a state this node answered: the answer was lost (a flood
            # can push it out of a reader's queue); the same answer, the law not run twice
            for sender, data in zip((self.commands_pub, self.state_pub), self.answer[1:]):
                if data is not None:
                    sender.publish(data)
        for t_ns in ready:
            x = self.states[t_ns]
            effort, internals = self.controller.update(contract.seconds(t_ns), x,
                                                       self.references[t_ns])
            command = self.command_wire.encode(None, effort.tolist())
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
        probe = probe_params((
            Param('system', 'arm', 'system: ' + ', '.join(SYSTEMS), choices=tuple(SYSTEMS)),
            Param('type', 'smc', 'controller type')))
        return [ControllerNode(probe['system'], probe['type'])]
    return spin_nodes(argv, build)


main = controller_main
