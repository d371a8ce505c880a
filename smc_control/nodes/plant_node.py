"""
Plant-simulator node: integrates a system, owns time, applies effort commands.

Publishes ``/joint_states`` (sensor_msgs/JointState) each control step,
``/diagnostics`` once a wall second (``nodes.diagnostics``), its URDF latched on
``/robot_description`` (``System.urdf``: a URDF arm's file, the analytic systems' written
from their parameters) and
``/clock`` (in lockstep at ``clock_rate``, see ``config.clock_interval``; in
realtime every step, after the step's command), and applies the
std_msgs/Float64MultiArray commands on ``/<controller>/commands`` of the
controller named by its ``controller`` parameter.  ``ros2 param set`` (or
``switch_controller``) changes it at the next step, or at the first step at or
after the simulated time ``switch_at`` set with it; the swap is latched on
``/<node>/active_controller``.  The package's controllers are managed
(lifecycle) nodes, which the swap activates and deactivates
(``nodes.managed``; ``switch_strictness`` says what happens when that fails).
Any node can be that controller, not only the package's own: a name is
accepted when its command topic has a publisher (the
forward_command_controller convention; its ``/<name>/state`` internals are
recorded if it publishes them), and refused with that reason otherwise.

Time.  In ``lockstep`` mode each step waits until the active controller has
answered the published state (and, when recording, with its internals, and
the reference node has sent the step's point, so that the bag is complete); results
then equal ``smc_control simulate``.  In ``realtime`` mode steps are paced to the wall
clock times ``real_time_factor`` and apply the latest valid command
(``smc_control.nodes.supervisor`` counts fresh, late and missing commands, and
zeroes the effort when the watchdog trips).

Crediting.  A controller answers with stamped commands (sensor_msgs/JointState
on ``/<controller>/joint_commands``, ``contract.joint_commands_topic``: the
package's controllers) or plain ones (Float64MultiArray on
``/<controller>/commands``).  A stamped command answers the step of its stamp
wherever it arrives: a resent answer that arrives a step late answers nothing
new, and a stamp of no published state is rejected.  A plain command answers
the step during which it arrives.  Once a controller has stamped commands,
plain ones on its topic are rejected.

Effort field.  When /joint_states of step k is published, the effort of step
k is not decided yet, so the live message carries the effort applied over the
previous step.  Bags (``-p bag:=DIR`` here, or the ``recorder``) store the
bag contract: JointState k with the effort applied over the step starting at
its stamp.

The controller manager's ``switch_controller`` and ``list_controllers`` are served too
(``manager_services``): a switch lands at the next step; a managed controller taken
out of ``active`` from outside leaves the loop at once.  Topic and service names are
relative, so a namespace moves the whole loop.

A command stamped with a time instead of an echoed state stamp (ros2_control's topic
hardware stamps with ``now()``) is credited, in realtime, to the latest state
published at or before it (``_credit``); lockstep takes exact echoes only.

The run's description: before the first step every loop node's parameters go into
``/run_config``; later changes are recorded from ``/parameter_events``.

Edges.  Every message is decoded and checked against the bag contract
(``bag.contract``) before it is used or recorded; what fails is counted,
warned about (rate-limited) and dropped.  More than one publisher on the
active controller's command topic is warned about and reported.  In lockstep
a peer that stays silent for ``peer_timeout`` wall seconds ends the run with
exit code 1 and a message naming it; the bag is closed.
"""

import collections
from dataclasses import dataclass
import math
import time
from typing import Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from . import node_parameters, wire
from .barrier import PeerTimeout, RECORDER_PROGRESS, StepBarrier
from .diagnostics import LoopDiagnostics
from .endpoints import LATCHED_QOS, publisher, relative, subscription
from .live_bag import LiveBag
from .managed import ControllerManager
from .manager_services import ManagerServices
from .pacer import Pacer
from .ros_params import declare_plant, DeclaredParams
from .supervisor import EffortSupervisor, STAT_LABELS
from .. import config as run_config
from ..bag import contract, fixed
from ..bag.writer import BagWriteError, run_config_text
from ..loop.plant import PlantIntegrator, SimulationDiverged
from ..strictness import STRICT
from ..systems import get_system

#: wall seconds between checks of the command topic's publishers
GRAPH_CHECK_PERIOD = 1.0
#: state publications remembered for crediting wall-clock stamped commands (``_credit``)
CREDIT_WINDOW = 1000
#: nanoseconds a wall-clock stamp may lie ahead of the plant's clock (same host: none)
CLOCK_SKEW_NS = 1_000_000
#: the plant's parameters that ask for a swap (its bag records the swap itself)
SWAP_PARAMETERS = ('controller', 'switch_at', 'switch_strictness')


@dataclass
class PendingSwitch:
    """A change of controller accepted, to take effect at the start of ``step``."""

    name: str
    step: int
    strict: bool
    #: a switch_controller request's future, given (ok, message) once the switch is applied
    done: Optional[Future] = None


def stamp_of(t_ns: int) -> Time:
    """Return an rclpy builtin_interfaces/Time for ``t_ns``."""
    sec, nanosec = contract.split_ns(t_ns)
    return Time(sec=sec, nanosec=nanosec)


class PlantNode(Node):
    """Simulate one system and close the loop over ROS topics."""

    def __init__(self, system_name: str, node_name: str = None, **node_kwargs):
        """Declare and validate every parameter, open the bag, create the endpoints."""
        system = get_system(system_name)
        super().__init__(node_name or system.node_name, **node_kwargs)
        self.declared = DeclaredParams(self)
        system, plant = declare_plant(self.declared, system)  # a URDF's joints size the rest
        self.system = system
        run = self.declared.declare(run_config.run_params(system), on_change=self._on_change,
                                    changeable=self.RUNTIME)
        switch = self.declared.declare(run_config.ros_run_params(), on_change=self._on_change,
                                       changeable=('switch_at', 'switch_strictness'))
        self.wait_for_recorder = switch['wait_for_recorder'] and run['mode'] == 'lockstep'
        self.publish_tf = switch['publish_tf']
        reference = self.declared.declare(system.reference_params, prefix='reference.')
        model = system.build_model(plant)  # rejects a non-physical plant before anything runs
        self.config = run_config.RunConfig(system, run['controller'], run, plant, reference)
        self.active = run['controller']
        #: (first step, controller) of each stretch of the run: whose commands a step applied
        self.history = [(0, self.active)]
        self.lockstep = run['mode'] == 'lockstep'  # read-only: fixed for the run
        self.pending = []  # accepted swaps, in the order of their steps
        self.integrator = PlantIntegrator(model, self.config.dt,
                                          run['substeps'], run['initial_state'],
                                          run['effort_limit'], run['state_limit'])
        self.supervisor = EffortSupervisor(system.n_inputs, run['watchdog_periods'])
        self.names = list(system.joint_names)
        self.n_joints = len(self.names)
        self.state_wire = fixed.joint_states(self.names)
        self.command_wire = fixed.float_array(system.n_inputs)
        self.actuated = list(system.actuated_joints)
        self.joint_command_wire = fixed.joint_commands(self.actuated)
        #: the controllers whose commands are stamped: their plain ones are not taken
        self.stamped = set()
        #: the controllers whose plain commands are subscribed to
        self.plain = set()
        self.reference_wire = fixed.reference(self.names)
        self.stats_wire = fixed.float_array(len(STAT_LABELS), STAT_LABELS)
        self.internals_wires = {}  # per controller, learnt from its first valid message
        self.rejects = wire.Rejects(self.get_logger())
        self.step = -1
        self.published_at = 0.0
        self.previous_effort = contract.recorded_effort((), self.n_joints)
        self.stop_requested = False
        self.clock_every = run_config.clock_interval(run)
        self.tick_step = 0
        self.tick_due = False
        self.callbacks_served = 0
        self._publishers_checked = -1.0
        self.started_at = None
        self.bag = LiveBag(run['bag'], self.get_logger()) if run['bag'] else None
        #: (wall time [ns], step) of the latest state publications, in realtime (``_credit``)
        self.published_wall = collections.deque(maxlen=CREDIT_WINDOW)
        self.period_ns = self.config.dt * 1e9
        rtf = run['real_time_factor']
        self.pacer = Pacer(self.config.dt / rtf if rtf > 0 else 0.0, self.get_logger(),
                           skip_ahead=not self.lockstep)

        self.clock_pub = publisher(self, Clock, contract.CLOCK)
        self.state_pub = publisher(self, JointState, contract.JOINT_STATES)
        self.stats_pub = publisher(self, Float64MultiArray, self.stats_topic)
        self.active_pub = publisher(self, String, contract.active_controller_topic(
            self.get_name()), LATCHED_QOS)
        self.config_pub = publisher(self, String, contract.RUN_CONFIG, LATCHED_QOS)
        self.description_pub = publisher(self, String, contract.ROBOT_DESCRIPTION, LATCHED_QOS)
        self.diagnostics_pub = publisher(self, DiagnosticArray, contract.DIAGNOSTICS)
        self.diagnostics = LoopDiagnostics(self.get_name(), run['rate'], run['mode'])
        self.builtin_names = [c for c in system.controllers if c != 'none']
        self.controller_names = []  # every controller subscribed to, built-in or not
        self.manager = ControllerManager(self, self.builtin_names)
        self.manager_services = ManagerServices(self)
        #: (step, controller, state) of each controller taken out of the loop from outside
        self.lost = []
        self._restoring = False
        #: a controller's command or state topic -> (step, bytes) of the last answer recorded
        self.recorded_answers = {}
        self._last_stamp = (None, None)  #: the (step, stamp) ``_t_ns`` computed last
        #: a stamped controller -> the step its latest command answered (a copy: an old one)
        self.last_stamp_step = {}
        self.barrier = StepBarrier(self, self.builtin_names, recording=self.bag is not None,
                                   run=run)
        if switch['switch_to']:
            self.pending.append(PendingSwitch(switch['switch_to'], self._switch_step(
                switch['switch_at']), switch['switch_strictness'] == STRICT))
        for name in self.builtin_names + [self.active, switch['switch_to']]:
            self._subscribe(name)
        if self.bag is not None:  # only a recording needs the reference
            subscription(self, JointTrajectory, contract.REFERENCE, self._on_reference,
                         raw=True)
        if self.wait_for_recorder:
            subscription(self, Clock, RECORDER_PROGRESS, self._on_recorder_progress, raw=True)
        if self.bag is not None:  # what changes during the run (node_parameters)
            subscription(self, ParameterEvent, node_parameters.PARAMETER_EVENTS,
                         self._on_parameter_event, raw=True, absolute=True)
        self.frames = self.tf_wire = self.tf_pub = None
        description, why_not = system.description(plant)
        if description is None:
            self.get_logger().warning(f'no {contract.ROBOT_DESCRIPTION} nor {contract.TF}: '
                                      f'{why_not}')
        else:
            self._publish_latched(self.description_pub, contract.ROBOT_DESCRIPTION,
                                  String(data=description))
            self._start_tf(description)
        self._announce_controller()

    def _start_tf(self, description: str):
        """
        Give every link's transform each step: recorded on /tf (and /tf_static) when recording.

        Published live too where tf2_msgs is installed (a full ROS install) and
        ``publish_tf`` is set; one line says which.
        """
        TFMessage, why_not = None, 'publish_tf is false: robot_state_publisher gives them'
        if self.publish_tf:
            try:
                from tf2_msgs.msg import TFMessage
            except ImportError:
                why_not = 'tf2_msgs, which a full ROS install has, is not installed'
        if self.bag is None and TFMessage is None:
            self.get_logger().info(f'{contract.TF}: not given (no bag to record it in, and '
                                   f'{why_not})')
            return
        from ..models.link_frames import LinkFrames
        self.frames = LinkFrames(description, self.names)
        self.tf_wire = fixed.TransformsMessage(self.frames.pairs)
        if TFMessage is not None:
            self.tf_pub = publisher(self, TFMessage, contract.TF)
        if self.frames.static_pairs:  # fixed joints: a tool frame, say
            static = fixed.TransformsMessage(self.frames.static_pairs).encode(
                0, self.frames.static())
            if TFMessage is not None:
                publisher(self, TFMessage, contract.TF_STATIC, LATCHED_QOS).publish(static)
            self._record_raw(contract.TF_STATIC, contract.TF_TYPE, static, 0)
        where = 'published live and recorded' if TFMessage is not None and self.bag else \
            'published live' if TFMessage is not None else \
            f'recorded in the bag (not published live: {why_not})'
        self.get_logger().info(f'{contract.TF} and {contract.TF_STATIC}: {where}')

    def _give_tf(self, t_ns: int) -> None:
        """Record (and publish) the transforms of the current state's links."""
        data = self.tf_wire.encode(t_ns, self.frames.transforms(
            self.integrator.state[:self.n_joints]))
        self._record_raw(contract.TF, contract.TF_TYPE, data, self.step)
        if self.tf_pub is not None:
            self.tf_pub.publish(data)

    @property
    def stats_topic(self) -> str:
        """Topic of the per-step loop statistics."""
        return f'/{self.get_name()}/loop_stats'

    def _subscribe(self, name):
        """
        Subscribe to controller ``name``'s stamped commands (and internals, when recording).

        Its plain commands are subscribed to once they have a publisher
        (``_command_publishers``): each subscription costs the loop's every wait.
        """
        if name in ('none', '') or name in self.controller_names:
            return
        self.controller_names.append(name)
        self.manager_services.watch(name)  # a lifecycle node's transitions (a plain node has none)
        subscription(self, JointState, contract.joint_commands_topic(name),
                     lambda data: self._on_joint_command(name, data), raw=True)
        if self.bag is not None:
            subscription(self, Float64MultiArray, contract.state_topic(name),
                         lambda data: self._on_controller_state(name, data), raw=True)
            if name in self.builtin_names:  # its changes, at the state they apply from
                subscription(self, ParameterEvent, contract.applied_parameters_topic(name),
                             lambda data: self._on_applied_parameters(name, data), raw=True)

    # parameters -----------------------------------------------------------------------
    #: the run parameters a running plant applies (the others are read-only)
    RUNTIME = ('controller', 'watchdog_periods', 'duration', 'effort_limit', 'state_limit')

    def _on_change(self, name, value):
        if name == 'controller':
            if self._restoring:  # a refused swap put the old name back: nothing to do
                return
            strict = self.declared.value('switch_strictness') == STRICT
            at = self.declared.value('switch_at')
            if at >= 0 and not self.declared.in_request('switch_at') and self._passed(at):
                # set by an earlier request, its time gone: a plain swap does not depend on it
                self.get_logger().warn(f'switch_at {at:g} s has passed (t = '
                                       f'{self._now_s():.4f} s): the swap to {value} is at the '
                                       'next step')
                at = -1.0
            step = self._switch_step(at)
            problem = self._missing(value)
            if problem and strict:
                raise ValueError(f'{problem} (switch_strictness strict)')
            self._subscribe(value)
            self._queue(PendingSwitch(value, step, strict))
            if self.step < 0 and step == 0:
                self.get_logger().warn(f'swap to {value} requested before the first step: '
                                       f'{value} runs from step 0, and {self.active} not at all')
        elif name == 'switch_at':
            self._switch_step(value)
        elif name == 'watchdog_periods':
            self.supervisor.watchdog_periods = value
        elif name in ('duration', 'effort_limit', 'state_limit'):
            self.config.run[name] = value
            self.integrator.effort_limit = self.config.run['effort_limit']
            self.integrator.state_limit = self.config.run['state_limit']

    def _now_s(self) -> float:
        """Return the simulated time of the current step [s] (0 before the first)."""
        return self._t_ns(max(self.step, 0)) * 1e-9

    def _queue(self, pending: PendingSwitch) -> None:
        """Queue a swap: a later request overrides the swaps it would come at or before."""
        self.pending = [p for p in self.pending if p.step < pending.step]
        self.pending.append(pending)

    def _first_step_at(self, at: float) -> int:
        """Return the first step at or after simulated time ``at``."""
        return math.ceil(round(at / self.config.dt, 6))

    def _passed(self, at: float) -> bool:
        """Whether simulated time ``at`` is before the first step a swap can still take."""
        return self._first_step_at(at) < self.step + 1

    def active_at(self, step: int) -> str:
        """Return the controller that was active at ``step`` (its commands are applied)."""
        for start, name in reversed(self.history):
            if step >= start:
                return name
        return self.history[0][1]

    def _switch_step(self, at: float) -> int:
        """Return the step a swap requested for simulated time ``at`` takes effect at."""
        now = self.step + 1  # the current step's state is out: the next one is the first free
        if at < 0:
            return now
        step = self._first_step_at(at)
        if step < now:
            raise ValueError(f'switch_at {at:g} s has passed: the plant is at step {self.step} '
                             f'(t = {self._now_s():.4f} s)')
        return step

    def _command_publishers(self, name: str) -> int:
        """
        Count the publishers of ``name``'s commands, plain and stamped.

        Note a controller that has stamped ones; subscribe to its plain ones
        once they have a publisher.
        """
        stamped = self.count_publishers(relative(contract.joint_commands_topic(name)))
        if stamped:
            self.stamped.add(name)
        plain = self.count_publishers(relative(contract.commands_topic(name)))
        if plain and name not in self.plain:
            self.plain.add(name)
            subscription(self, Float64MultiArray, contract.commands_topic(name),
                         lambda data: self._on_command(name, data), raw=True)
        return stamped + plain

    def _missing(self, name: str):
        """Return why controller ``name`` cannot be swapped in now, or None."""
        if name != 'none' and self._command_publishers(name) == 0:
            return (f'no publisher on {contract.commands_topic(name)} nor on '
                    f'{contract.joint_commands_topic(name)}: start the controller {name!r} '
                    'first (it publishes std_msgs/Float64MultiArray or stamped '
                    'sensor_msgs/JointState efforts there)')
        return None

    def _apply_switch(self, executor):
        """
        Make the pending controller the active one, before this step's state is published.

        A managed new controller is activated and the old one deactivated within
        this step; what cannot be done follows the request's strictness.
        """
        pending = self.pending.pop(0)
        old, new = self.active, pending.name
        if not self.pending:
            self._reset_switch_at()
        if new == old:
            return self._answer(pending, True, '')
        timeout = self.config.run['peer_timeout']
        problem = self._missing(new)
        if problem is None and new != 'none' and self.manager.managed(new):
            ok, problem = self.manager.change(executor, new, 'activate', timeout)
        if problem and pending.strict:
            self.get_logger().error(f'swap to {new} at step {self.integrator.step_index} not '
                                    f'done: {problem}; {old} stays active')
            self._restore_controller(old)
            return self._answer(pending, False, f'Could not switch to {new}: {problem}')
        if old in self.manager.active:
            ok, why = self.manager.change(executor, old, 'deactivate', timeout)
            if not ok:
                self.get_logger().warn(f'swapping out {old}: {why}')
        if problem:  # best effort: the old one is out, the new one could not come in
            self.get_logger().warn(f'swap to {new} at step {self.integrator.step_index}: '
                                   f'{problem}; running with zero effort (switch_strictness '
                                   'best_effort)')
            new = 'none'
            self._restore_controller(new)
        self.active = new
        # what arrived while the transitions were served answers the previous step; the swap
        # is recorded at the step it takes effect at
        self.step = self.integrator.step_index
        self.history.append((self.step, new))
        if pending.done is not None:  # the parameter shows what the service switched to
            self._restore_controller(new)
        self._announce_controller()
        self._answer(pending, True, '' if new == pending.name else
                     f'{pending.name} could not be activated ({problem}); none is active')

    @staticmethod
    def _answer(pending: PendingSwitch, ok: bool, message: str) -> None:
        """Give a switch_controller request its answer, once its switch is applied."""
        if pending.done is not None and not pending.done.done():
            pending.done.set_result((ok, message))

    # the controller manager's side (manager_services) -------------------------------------
    @property
    def effort_interfaces(self) -> list:
        """Return the command interfaces every controller claims: each actuated joint's effort."""
        return [f'{joint}/effort' for joint in self.actuated]

    def controller_type(self, name: str) -> str:
        """Return a controller's type as list_controllers gives it."""
        if name in self.system.controllers:
            cls = self.system.controller_class(name)
            return f'smc_control/{cls.__name__}'
        return f'topic {contract.commands_topic(name)} (a node of its own)'

    def request_switch(self, name: str, strict: bool, done: Future) -> PendingSwitch:
        """Switch to ``name`` at the next step; ``done`` gets (ok, message) once applied."""
        self._subscribe(name)
        pending = PendingSwitch(name, self.step + 1, strict, done)
        self._queue(pending)
        self.get_logger().info(f'switch_controller: {self.active} -> {name} at step '
                               f'{pending.step} (requested at step {self.step})')
        return pending

    def cancel_switch(self, pending: PendingSwitch) -> None:
        """Drop a requested switch that has not been applied (its request timed out)."""
        if pending in self.pending:
            self.pending.remove(pending)

    def lifecycle_changed(self, name: str, label: str) -> None:
        """
        Take the active controller out of the loop when it leaves ``active`` from outside.

        As ros2_control stops updating a controller that is no longer active, its
        commands are no longer applied: from this step the plant runs with zero
        effort (controller ``none``), says so in its log, its bag (the active
        controller) and /diagnostics, and lockstep stops waiting for its answers.
        """
        # only a controller the plant has activated can be taken out (a configure that
        # arrives before its activation is no news)
        if name != self.active or label == 'active' or name in self.manager.changing \
                or name not in self.manager.active:
            return
        self.manager.active.discard(name)
        step = max(self.step, 0)
        self.lost.append((step, name, label))
        self.get_logger().error(f'{name} went {label!r} from outside at step {step} (t = '
                                f'{self._now_s():.4f} s): its commands are no longer applied; '
                                'running with zero effort (controller none)')
        self.active = 'none'
        self.history.append((step, 'none'))
        self._restore_controller('none')
        self._announce_controller()

    def _reset_switch_at(self):
        """Set ``switch_at`` back to -1 once a swap used it: the next swap is at the next step."""
        if self.declared.value('switch_at') >= 0:
            self.set_parameters([Parameter('switch_at', value=-1.0)])

    def _restore_controller(self, name):
        """Show in the ``controller`` parameter the controller that is really active."""
        self._restoring = True
        try:
            self.set_parameters([Parameter('controller', value=name)])
        finally:
            self._restoring = False

    def _activate_first(self, executor, wait: bool):
        """
        Activate the run's first controller when it is managed; say if it cannot be.

        ``wait``: wait for its lifecycle service (lockstep has discovered it
        already; realtime tries again each graph check until it is there).
        """
        name = self.active
        if name == 'none' or name in self.manager.active or not self.manager.managed(name):
            return
        if not wait and not self.manager.ready(name):
            return
        ok, problem = self.manager.change(executor, name, 'activate',
                                          self.config.run['peer_timeout'] if wait else 1.0)
        if not ok and wait:
            raise PeerTimeout(f'the active controller cannot be activated: {problem}')
        if not ok:
            self.get_logger().warn(f'{problem}; trying again', throttle_duration_sec=10.0)

    def _announce_controller(self):
        self._publish_latched(self.active_pub,
                              contract.active_controller_topic(self.get_name()),
                              String(data=self.active))
        self.get_logger().info(f'active controller: {self.active} (from step '
                               f'{max(self.step, 0)}, t = {self._now_s():.4f} s)')

    def _publish_latched(self, publisher, topic, msg):
        publisher.publish(msg)
        self._record(topic, msg, max(self.step, 0))

    # incoming -----------------------------------------------------------------------------
    def _on_command(self, name, data):
        """Take a plain command: it answers the step during which it arrives."""
        self.callbacks_served += 1
        arrival = time.monotonic()
        topic = contract.commands_topic(name)
        if name in self.stamped:
            return self.rejects(topic, f'{name} answers with stamped commands on '
                                f'{contract.joint_commands_topic(name)}: a plain one is not taken')
        fast = self.command_wire.decode(data)  # the bag's layout
        if fast is not None:
            values = fast[1][0]
        else:  # another publisher's: the full deserializer, None for malformed bytes
            msg, data = wire.take(data, Float64MultiArray)  # data: as decoders read it
            values = None if msg is None else msg.data
        self._take_command(name, topic, values, self.step, arrival, data)

    def _on_joint_command(self, name, data):
        """Take a stamped command: it answers the step of its stamp."""
        self.callbacks_served += 1
        arrival = time.monotonic()
        topic = contract.joint_commands_topic(name)
        fast = self.joint_command_wire.decode(data)  # the package's controllers' layout
        if fast is not None:  # the template's joints; the values are checked by ``offer``
            t_ns, (values,) = fast
        else:
            msg = wire.deserialize(data, JointState)
            problem = 'not a JointState' if msg is None else (
                contract.joint_command_problem(msg.name, msg.effort)
                or contract.same_joints_problem(msg.name, self.actuated)
                or contract.stamp_problem(msg.header.stamp))
            if problem:
                return self.rejects(topic, problem)
            t_ns, names = contract.stamp_ns(msg.header.stamp), list(msg.name)
            values = [float(msg.effort[names.index(joint)]) for joint in self.actuated]
        step = self._echoed_step(t_ns)
        if step is None and not self.lockstep:
            step = self._credit(t_ns)
        if step is None:
            return self.rejects(topic, f'stamp {t_ns * 1e-9:.9f} s is no published state '
                                f'(the newest is step {self.step})' + (
                                    '' if self.lockstep else ' nor a time of this run'))
        self.stamped.add(name)
        self.last_stamp_step[name] = step
        if self.supervisor.outdated(name, step):  # counted: a newer answer is held
            return
        self._take_command(name, topic, values, step, arrival, None)

    def _take_command(self, name, topic, values, step, arrival, recorded):
        """
        Offer a decoded command that answers ``step``; record it.

        ``recorded``: its bytes in the bag's layout (None: encoded from ``values``).
        A command of the active controller that answers a state from before it came
        into the loop (a node of its own publishes all along) is stale: never applied.
        """
        if name == self.active and self.active_at(step) != name:
            self.supervisor.stale += 1
            return
        reason = self.supervisor.offer(name, values, step, arrival)
        if reason:  # a rejected command answers no step: lockstep waits for a valid one
            return self.rejects(topic, reason)
        if step == self.step:
            self.barrier.heard(name, 'commands')
            if self.tick_due and name == self.active:
                self._tick()  # the step's answer is in: the loop is idle until the next step
        # only valid commands reach the bag, as the integrator, at the step they answer, and
        # only the active controller's: a node swapped out may go on publishing
        if self.bag is not None and self.active_at(step) == name:
            if recorded is None:
                recorded = self.command_wire.encode(None, values)
            self._record_answer(contract.commands_topic(name), recorded, step)

    def _echoed_step(self, t_ns: int):
        """Return the step whose state is stamped ``t_ns``, if it is published yet, or None."""
        step = contract.step_of(t_ns, self.config.dt)
        return step if self._t_ns(step) == t_ns and step <= self.step else None

    def _credit(self, t_ns: int):
        """
        Return the step a realtime command stamped with a time answers, or None.

        ros2_control's topic hardware (topic_based_hardware_interfaces) stamps what it
        writes with its node's ``now()``, not with the state it answers.  A wall-clock
        stamp answers the latest state published at or before it.  A simulation-time
        stamp between two steps (a node's clock that runs between ticks) answers the
        state before it; one that is a step's stamp is that step's (such a node's clock
        ticks before the state: ``_publish_state``).
        """
        current = self._t_ns(self.step)
        if 0 <= t_ns <= current:
            return min(math.floor(t_ns / self.period_ns), self.step)
        if t_ns > time.time_ns() + CLOCK_SKEW_NS:  # from the future: no clock of this host
            return None
        for published_ns, step in reversed(self.published_wall):
            if published_ns <= t_ns:
                return step
        return None  # older than every state remembered

    def _on_controller_state(self, name, data):
        self.callbacks_served += 1
        topic = contract.state_topic(name)
        layout = self.internals_wires.get(name)
        fast = layout.decode(data) if layout is not None else None
        if fast is not None:
            problem = contract.array_problem(fast[1][0])
        else:
            msg, data = wire.take(data, Float64MultiArray)
            if msg is None:
                return self.rejects(topic, 'not a Float64MultiArray')
            labels = [dim.label for dim in msg.layout.dim]
            problem = contract.array_problem(msg.data, labels=labels)
            if problem is None and layout is None:
                self.internals_wires[name] = fixed.float_array(len(msg.data), labels)
        if problem:
            return self.rejects(topic, problem)
        # the internals follow their command; after a copy of an older answer (a nudge's) come
        # the copied internals, already recorded at that answer's step: not this step's
        answered = self.last_stamp_step.get(name, self.step)
        if answered < self.step and self._recorded(topic, answered, data):
            return
        self.barrier.heard(name, 'state')
        self._record_answer(topic, data, self.step)

    def _recorded(self, topic, step, data) -> bool:
        """Whether ``data`` is the answer to ``step`` recorded last on ``topic``."""
        return self.recorded_answers.get(topic) == (step, bytes(data))

    def _record_answer(self, topic, data, step):
        """Record an answer to ``step`` on ``topic``, once: a nudge may bring it again."""
        if not self._recorded(topic, step, data):
            self.recorded_answers[topic] = (step, bytes(data))
            self._record_raw(topic, contract.ARRAY_TYPE, data, step)

    def _on_reference(self, data):
        self.callbacks_served += 1
        fast = self.reference_wire.decode(data)
        if fast is not None:
            t_ns, arrays = fast
            problem = contract.reference_problem(self.names, *arrays)
        else:
            msg, data = wire.take(data, JointTrajectory)
            if msg is None or not msg.points:
                return self.rejects(contract.REFERENCE, 'not a JointTrajectory with a point')
            point = msg.points[0]
            t_ns = contract.stamp_ns(msg.header.stamp)
            problem = (contract.reference_problem(msg.joint_names, point.positions,
                                                  point.velocities, point.accelerations)
                       or contract.same_joints_problem(msg.joint_names, self.names))
        if problem:
            return self.rejects(contract.REFERENCE, problem)
        # the reference node publishes a step ahead: its stamp, not our step, places it
        step = contract.step_of(t_ns, self.config.dt)
        # a nudged step may bring a second copy; points past the run's end are not part of it
        if self.barrier.reference_seen < step < self._total_steps():
            self._record_raw(contract.REFERENCE, contract.TRAJECTORY_TYPE, data, step)
            self.barrier.reference_seen = step

    def _on_recorder_progress(self, data):
        self.callbacks_served += 1
        msg, _ = wire.take(data, Clock)
        if msg is None:
            return self.rejects(RECORDER_PROGRESS, 'not a rosgraph_msgs/Clock')
        # the recorder cannot be past the published state: a peer that says so is not heeded
        step = contract.step_of(contract.stamp_ns(msg.clock), self.config.dt)
        self.barrier.recorded = max(self.barrier.recorded, min(step, self.step))

    # recording ----------------------------------------------------------------------------
    def _t_ns(self, step):
        if step != self._last_stamp[0]:  # a step's stamp is asked for several times
            self._last_stamp = (step, contract.step_ns(step, self.config.dt))
        return self._last_stamp[1]

    def _clock_message(self, step) -> Clock:
        return Clock(clock=stamp_of(self._t_ns(step)))

    def _record(self, topic, msg, step):
        if self.bag is not None:
            self.bag.write(topic, self._t_ns(step), msg)

    def _record_raw(self, topic, msgtype, data, step):
        if self.bag is not None and step >= 0:
            self.bag.write_raw(topic, msgtype, self._t_ns(step), data)

    def _record_step(self, applied, stats) -> list:
        """
        Record the current step (/clock tick, state, link transforms, stats); return its effort.

        A step is recorded when complete, so an interrupted one leaves no half;
        its JointState carries the effort applied over it (``contract.recorded_effort``).
        """
        joint_effort = contract.recorded_effort(applied.tolist(), self.n_joints)
        if self.bag is not None:
            if self.tick_step == self.step:
                self._record(contract.CLOCK, self._clock_message(self.step), self.step)
            self._record_raw(contract.JOINT_STATES, contract.JOINT_STATE_TYPE,
                             self._state_bytes(joint_effort), self.step)
        if self.frames is not None:
            self._give_tf(self._t_ns(self.step))
        listened = self.stats_pub.get_subscription_count() > 0
        if self.bag is not None or listened:
            data = self.stats_wire.encode(None, stats)
            if listened:  # a publication nobody reads still costs the middleware a write
                self.stats_pub.publish(data)
            self._record_raw(self.stats_topic, contract.ARRAY_TYPE, data, self.step)
        return joint_effort

    # stepping -----------------------------------------------------------------------------
    def _check_publishers(self, executor):
        """
        Once per GRAPH_CHECK_PERIOD, count the publishers of the active command topic.

        In realtime, also activate the first controller once it is discovered.
        """
        now = time.monotonic()
        if self.active == 'none' or now - self._publishers_checked < GRAPH_CHECK_PERIOD:
            return
        self._publishers_checked = now
        if not self.lockstep:
            self._activate_first(executor, wait=False)
        self._check_namesakes()
        count = self._command_publishers(self.active)
        if self.supervisor.observe_publishers(count):
            taken = ('its plain commands are rejected' if self.active in self.stamped
                     else 'commands from all of them are applied')
            self.get_logger().warn(f'{count} publishers on the active command topics '
                                   f'({contract.commands_topic(self.active)}, '
                                   f'{contract.joint_commands_topic(self.active)}): {taken}',
                                   throttle_duration_sec=10.0)

    def _check_namesakes(self):
        """Count the nodes of this plant's name and namespace; say loudly when not alone."""
        own = (self.get_name(), self.get_namespace())
        count = sum((name, namespace) == own
                    for name, namespace in self.get_node_names_and_namespaces())
        if count > 1 and count > self.supervisor.namesakes:
            self.get_logger().error(
                f'{count} nodes are named {self.get_fully_qualified_name()} on this domain: '
                'their controllers answer on the same topics, so this run is not the one it '
                'claims (commands of another plant are applied); give each plant its own name '
                '(-r __node:=NAME) or domain (ROS_DOMAIN_ID)')
        self.supervisor.namesakes = max(self.supervisor.namesakes, count)

    def _state_bytes(self, effort) -> bytes:
        x = self.integrator.state.tolist()
        return self.state_wire.encode(self._t_ns(self.step), x[:self.n_joints],
                                      x[self.n_joints:], effort)

    def _publish_state(self) -> bytes:
        data = self._state_bytes(self.previous_effort)
        self.barrier.new_step()
        # in realtime, a node of its own in the loop may stamp its commands with its clock
        # (ros2_control's topic hardware: now()); under use_sim_time that clock is /clock,
        # so the step's tick goes first and the command of this step carries its stamp
        tick_first = not self.lockstep and self.active not in self.builtin_names + ['none']
        if tick_first:
            self._tick()
        if not self.lockstep:  # what a command stamped with the wall clock is credited by
            # taken before the publication: a reader may stamp its answer before it returns
            self.published_wall.append((time.time_ns(), self.step))
        self.published_at = time.monotonic()
        self.state_pub.publish(data)  # first: it is on the loop's critical path, /clock is not
        if self.lockstep:
            if self.step % self.clock_every == 0:
                self._tick()
        elif not tick_first:
            self.tick_due = True
        return data

    def _tick(self):
        """
        Publish the /clock tick of this step.

        Lockstep ticks at ``clock_rate``, right after the state.  Realtime
        ticks every step, once the step's command is in (or at the step's
        end), in the idle rest of the period: a tick makes the reference node
        publish, and a burst of points sent while the controller computed
        made the tick's steps the late ones.
        """
        self.tick_due = False
        self.tick_step = self.step
        self.clock_pub.publish(self._clock_message(self.step))

    def _nudge(self, state_data):
        """Publish /joint_states again, and the last /clock tick, for a peer that missed them."""
        self.state_pub.publish(state_data)
        # a repeated tick makes the reference node send its points from that tick on again
        self.clock_pub.publish(self._clock_message(self.tick_step))

    def _stopped(self) -> bool:
        return self.stop_requested

    def wait_for_peers(self, executor):
        """
        In lockstep, wait until the loop's peers are discovered (``StepBarrier``).

        Then activate the first controller: in lockstep before the first step,
        in realtime as soon as its lifecycle service is discovered.
        """
        if self.lockstep and self.active != 'none':
            name = self.active
            topics = [contract.JOINT_STATES, contract.REFERENCE, contract.CLOCK,
                      contract.commands_topic(name), contract.joint_commands_topic(name)]
            self.barrier.wait_for_discovery(
                executor, name, lambda: self._command_publishers(name) > 0,
                lambda: not self.manager.managed(name) or self.manager.ready(name),
                self._stopped, topics if self.wait_for_recorder else None)
        if not self._stopped():
            self._describe_run(executor)
            self._activate_first(executor, wait=self.lockstep)

    def _loop_nodes(self) -> list:
        """Return the names of the loop's other nodes (controllers, reference) on the graph."""
        here = {name for name, namespace in self.get_node_names_and_namespaces()
                if namespace == self.get_namespace()}
        return [name for name in self.controller_names + ['reference'] if name in here]

    def _describe_run(self, executor):
        """
        Publish (and record) /run_config with every loop node's parameters at the start.

        The package's controllers give their gains, the reference node its
        reference; any other controller all its parameters, in a section of its own.
        """
        others, references = {}, {}
        for name in self._loop_nodes():
            values = node_parameters.fetch(self, executor, name, 2.0 if self.lockstep else 0.5)
            if values is None:
                self.get_logger().warn(f'{name} gave no parameters: /run_config lacks them')
                continue
            references[name] = {key.split('.', 1)[1]: value for key, value in values.items()
                                if key.startswith('reference.')}
            if name == 'reference':
                self.config.reference.update(references[name])
            elif name in self.system.controllers:
                gains = {p.name for p in self.system.controller_class(name).PARAMS}
                self.config.controllers[name] = {k: v for k, v in values.items() if k in gains}
            else:
                others[name] = node_parameters.nest(values)
        for name, reference in references.items():
            if name in self.system.controllers and reference != self.config.reference:
                # an RBF network places its centres on the reference it is given
                self.get_logger().warn(f'{name} was given another reference than the '
                                       'reference node: /run_config records the reference '
                                       "node's (give both the same reference.*)")
        self._publish_latched(self.config_pub, contract.RUN_CONFIG,
                              String(data=run_config_text(self.config, nodes=others)))

    def _on_parameter_event(self, data):
        """Record a change of a loop node's parameters at the step it arrives in."""
        self.callbacks_served += 1
        msg, data = wire.take(data, ParameterEvent)
        if msg is None:
            return self.rejects(node_parameters.PARAMETER_EVENTS, 'not a ParameterEvent')
        if not (msg.changed_parameters or msg.deleted_parameters):
            return  # declarations: the values at the start are in /run_config
        if msg.node == self.get_fully_qualified_name() and all(
                p.name in SWAP_PARAMETERS for p in msg.changed_parameters) \
                and not msg.deleted_parameters:
            return  # a swap: recorded as the active controller, at the step it lands on
        namespace = self.get_namespace().rstrip('/')
        outside = [name for name in self.controller_names if name not in self.builtin_names]
        if msg.node not in {f'{namespace}/{name}' for name in
                            outside + ['reference', self.get_name()]}:
            return  # another loop's node, a tool's, or a package controller's (applied_)
        self._record_raw(node_parameters.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                         data, max(self.step, 0))

    def _on_applied_parameters(self, name, data):
        """Record a package controller's change at the state it applies from (its stamp)."""
        self.callbacks_served += 1
        topic = contract.applied_parameters_topic(name)
        msg, data = wire.take(data, ParameterEvent)
        problem = 'not a ParameterEvent' if msg is None else contract.stamp_problem(msg.stamp)
        if problem is None:
            t_ns = contract.stamp_ns(msg.stamp)
            step = self._echoed_step(t_ns)
            if step is None:
                problem = f'stamp {t_ns * 1e-9:.9f} s is no published state'
            elif msg.node != f'{self.get_namespace().rstrip("/")}/{name}':
                problem = f'{msg.node[:80]!r} is not {name}'
        if problem:
            return self.rejects(topic, problem)
        self._record_raw(node_parameters.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                         data, step)

    def _serve_step(self, executor, state_data):
        """Serve callbacks until the step may end: answered in lockstep, its deadline if paced."""
        if self.lockstep:
            active = self.active  # taken out of the loop from outside: not waited for
            self.barrier.wait(executor, self.step, active, lambda: self._nudge(state_data),
                              lambda: self._stopped() or self.active != active)
            if self.wait_for_recorder:
                self.barrier.keep_pace_with_recorder(executor, self.step, self._stopped)
        if not self.lockstep or self.pacer.period:
            self.pacer.spin_until_deadline(executor, self._stopped,
                                           lambda: self.callbacks_served)
        if self.tick_due:
            self._tick()

    def _decide_effort(self):
        """Return the step's effort and loop statistics (``EffortSupervisor.decide``)."""
        controller = None if self.active == 'none' else self.active
        trips = self.supervisor.watchdog_trips
        effort, stats = self.supervisor.decide(controller, self.step, self.published_at)
        if self.supervisor.watchdog_trips > trips:
            self.get_logger().warn(f'watchdog: no command from {controller} for '
                                   f'{self.supervisor.watchdog_periods} periods; '
                                   'applying zero effort')
        return effort, stats

    def run(self, executor) -> int:
        """Step until ``duration`` (0: until stopped); return the process exit code."""
        if not self.lockstep and self.pacer.period == 0.0:
            self.get_logger().error('realtime mode needs real_time_factor > 0')
            return 2
        code = 0
        try:
            self.wait_for_peers(executor)
            self.started_at = self.pacer.start()
            while not self.stop_requested:
                if self.integrator.step_index >= self._total_steps():
                    break
                while self.pending and self.integrator.step_index >= self.pending[0].step:
                    self._apply_switch(executor)
                self._check_publishers(executor)
                self.step = self.integrator.step_index
                state_data = self._publish_state()
                self.pacer.next_step()
                self._serve_step(executor, state_data)
                if self.stop_requested:
                    break
                effort, stats = self._decide_effort()
                applied = self.integrator.saturate(effort)
                # recorded before it is integrated: a step that diverges is still in the bag
                self.previous_effort = self._record_step(applied, stats)
                self.integrator.step(applied)
                now = time.monotonic()
                if self.diagnostics.due(now):
                    self._report_diagnostics(now)
        except (SimulationDiverged, PeerTimeout, BagWriteError) as error:
            self.get_logger().error(f'stopping: {error}')
            code = 1
            if self.integrator.step_index == 0 and self.bag is not None:
                self.bag.abort()  # the run never started: no bag of nothing
                self.bag = None
        finally:
            self.close()
        self.get_logger().info(self.report())
        return code

    def _report_diagnostics(self, now):
        """Publish (and record) the loop's diagnostics, stamped with the current step."""
        msg = self.diagnostics.report(now, stamp_of(self._t_ns(self.step)),
                                      self.integrator.step_index, self.supervisor, self.active,
                                      sum(self.rejects.counts.values()), self.lost)
        self.diagnostics_pub.publish(msg)
        self._record(contract.DIAGNOSTICS, msg, self.step)

    def _total_steps(self):
        """Return the run's length in steps (infinite for duration 0: until stopped)."""
        duration = self.config.run['duration']
        return round(duration / self.config.dt) if duration > 0 else float('inf')

    def report(self) -> str:
        """Summarize the run's commands: fresh, late, missing, rejected, watchdog."""
        s = self.supervisor
        latencies = s.latencies
        steps = self.integrator.step_index
        wall = time.monotonic() - self.started_at if self.started_at else 0.0
        text = (f'{steps} steps in {wall:.3f} s wall ({steps / max(wall, 1e-9):.0f} steps/s), '
                f'{latencies.count} fresh commands, {s.late} late, {s.missing} missing, '
                f'{s.rejected} rejected, {s.watchdog_trips} watchdog trips')
        if latencies.count:
            p50, p90, p99 = (1e3 * latencies.quantile(q) for q in (0.5, 0.9, 0.99))
            text += (f'; command latency p50 {p50:.3f} ms, p90 {p90:.3f} ms, p99 {p99:.3f} ms,'
                     f' max {1e3 * latencies.maximum:.3f} ms')
        if s.stale:
            text += f'; {s.stale} stale (answers older than the one held)'
        if s.most_publishers > 1:
            text += f'; up to {s.most_publishers} publishers on the active command topic'
        for step, name, label in self.lost:
            text += f'; {name} went {label} from outside at step {step}'
        others = self.rejects.summary()
        if others:
            text += f'; rejected messages: {others}'
        return text

    def close(self):
        """Close the bag (idempotent), so an interrupted run leaves a readable one."""
        bag, self.bag = self.bag, None
        if bag is not None:
            bag.close()
