"""
Plant-simulator node: integrates a system, owns time, applies effort commands.

Publishes ``/joint_states`` (sensor_msgs/JointState) each control step,
``/diagnostics`` once a wall second (``nodes.diagnostics``), its URDF latched on
``/robot_description`` (``System.urdf``: a URDF arm's file, the analytic systems' written
from their parameters) and
``/clock`` (in lockstep at ``clock_rate``, see ``config.clock_interval``; in
realtime every step, after the step's command), and applies the
std_msgs/Float64MultiArray commands on ``/<controller>/commands`` of the
controller named by its ``controller`` parameter, which ``ros2 param set``
changes at the next step (the switch is latched on
``/<node>/active_controller``).  Any node can be that controller, not only the
package's own: a name is accepted when its command topic has a publisher (the
forward_command_controller convention; its ``/<name>/state`` internals are
recorded if it publishes them), and refused with that reason otherwise.

Time.  In ``lockstep`` mode each step waits until the active controller has
answered the published state (and, when recording, every other live
controller and the reference node, so that the bag is complete); results
then equal ``smc_control simulate``.  In ``realtime`` mode steps are paced to the wall
clock times ``real_time_factor`` and apply the latest valid command
(``smc_control.supervisor`` counts fresh, late and missing commands, and
zeroes the effort when the watchdog trips).

Effort field.  When /joint_states of step k is published, the effort of step
k is not decided yet, so the live message carries the effort applied over the
previous step.  Bags (``-p bag:=DIR`` here, or the ``recorder``) store the
bag contract: JointState k with the effort applied over the step starting at
its stamp.

Edges.  Every message is decoded and checked against the bag contract
(``bag.contract``) before it is used or recorded; what fails is counted,
warned about (rate-limited) and dropped.  More than one publisher on the
active controller's command topic is warned about and reported.  In lockstep
a peer that stays silent for ``peer_timeout`` wall seconds ends the run with
exit code 1 and a message naming it; the bag is closed.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from trajectory_msgs.msg import JointTrajectory

from . import wire
from .diagnostics import LoopDiagnostics
from .endpoints import LATCHED_QOS, publisher, subscription
from .ros_params import declare_plant, DeclaredParams
from .. import config as run_config
from ..bag import contract
from ..bag.writer import BagWriteError, BagWriter, run_config_text
from ..simulation import PlantIntegrator, SimulationDiverged
from ..supervisor import EffortSupervisor, STAT_LABELS
from ..systems import get_system

#: a live controller that has not answered for this long (wall s) is no longer waited for
PEER_TIMEOUT = 2.0
#: wall seconds between checks of the command topic's publishers
GRAPH_CHECK_PERIOD = 1.0
#: wall seconds between flushes of a live recording (what a killed process can lose)
BAG_FLUSH_INTERVAL = 1.0


class PeerTimeout(RuntimeError):
    """In lockstep, a peer the loop needs stayed silent for ``peer_timeout``."""


def stamp_of(t_ns: int):
    """Return a builtin_interfaces/Time for ``t_ns``."""
    from builtin_interfaces.msg import Time
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def labelled_array(values, labels=()) -> Float64MultiArray:
    """Build a Float64MultiArray whose layout names each value."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=1, stride=1) for label in labels]
    msg.data = [float(v) for v in values]
    return msg


class PlantNode(Node):
    """Simulate one system and close the loop over ROS topics."""

    def __init__(self, system_name: str, node_name: str = None, **node_kwargs):
        """Declare and validate every parameter, open the bag, create the endpoints."""
        system = get_system(system_name)
        super().__init__(node_name or system.node_name, **node_kwargs)
        self.declared = DeclaredParams(self)
        system, plant = declare_plant(self.declared, system)  # a URDF's joints size the rest
        self.system = system
        run = self.declared.declare(run_config.run_params(system), on_change=self._on_change)
        reference = self.declared.declare(system.reference_params, prefix='reference.')
        model = system.build_model(plant)  # rejects a non-physical plant before anything runs
        self.config = run_config.RunConfig(system, run['controller'], run, plant, reference)
        self.active = run['controller']
        self.lockstep = run['mode'] == 'lockstep'  # read-only: fixed for the run
        self.pending_switch = None
        self.integrator = PlantIntegrator(model, self.config.dt,
                                          run['substeps'], run['initial_state'],
                                          run['effort_limit'], run['state_limit'])
        self.supervisor = EffortSupervisor(system.n_inputs, run['watchdog_periods'])
        self.names = list(system.joint_names)
        self.n_joints = len(self.names)
        self.state_wire = wire.joint_states(self.names)
        self.command_wire = wire.float_array(system.n_inputs)
        self.reference_wire = wire.reference(self.names)
        self.internals_wires = {}  # per controller, learnt from its first valid message
        self.rejects = wire.Rejects(self.get_logger())
        self.step = -1
        self.published_at = 0.0
        self.previous_effort = contract.recorded_effort((), self.n_joints)
        self.stop_requested = False
        self.replies = {}
        self.silent_since = {}
        self.reference_seen = -1
        self.clock_every = run_config.clock_interval(run)
        self.tick_step = 0
        self.tick_due = False
        self.callbacks_served = 0
        self._graph_checked = -1.0
        self._publishers_checked = -1.0
        self._live, self._reference_live = set(), False
        self.started_at = None
        self.bag = (BagWriter(run['bag'], flush_interval=BAG_FLUSH_INTERVAL)
                    if run['bag'] else None)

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
        self._stateful = set(self.builtin_names)  # controllers that publish internals
        for name in self.builtin_names + [self.active]:
            self._subscribe(name)
        if self.bag is not None:  # only a recording needs the reference
            subscription(self, JointTrajectory, contract.REFERENCE, self._on_reference,
                         raw=True)
        self._publish_latched(self.config_pub, contract.RUN_CONFIG,
                              String(data=run_config_text(self.config)))
        try:  # a p-vector need not be realizable as links; the run does not need a drawing
            self.description_pub.publish(String(data=system.urdf(plant)))
        except ValueError as error:
            self.get_logger().warning(f'no {contract.ROBOT_DESCRIPTION}: {error}')
        self._announce_controller()

    @property
    def stats_topic(self) -> str:
        """Topic of the per-step loop statistics."""
        return f'/{self.get_name()}/loop_stats'

    def _subscribe(self, name):
        """Subscribe to controller ``name``'s commands (and internals, when recording)."""
        if name == 'none' or name in self.controller_names:
            return
        self.controller_names.append(name)
        subscription(self, Float64MultiArray, contract.commands_topic(name),
                     lambda data: self._on_command(name, data), raw=True)
        if self.bag is not None:
            subscription(self, Float64MultiArray, contract.state_topic(name),
                         lambda data: self._on_controller_state(name, data), raw=True)

    # parameters -----------------------------------------------------------------------
    def _on_change(self, name, value):
        if name == 'controller':
            topic = contract.commands_topic(value)
            if value != 'none' and self.count_publishers(topic) == 0:
                raise ValueError(f'no publisher on {topic}: start the controller {value!r} '
                                 'first (it publishes std_msgs/Float64MultiArray efforts there)')
            self._subscribe(value)
            self.pending_switch = value
        elif name == 'watchdog_periods':
            self.supervisor.watchdog_periods = value
        elif name in ('duration', 'effort_limit', 'state_limit'):
            self.config.run[name] = value
            self.integrator.effort_limit = self.config.run['effort_limit']
            self.integrator.state_limit = self.config.run['state_limit']

    def _announce_controller(self):
        self._publish_latched(self.active_pub,
                              contract.active_controller_topic(self.get_name()),
                              String(data=self.active))
        self.get_logger().info(f'active controller: {self.active}')

    def _publish_latched(self, publisher, topic, msg):
        publisher.publish(msg)
        self._record(topic, msg, max(self.step, 0))

    # incoming -----------------------------------------------------------------------------
    def _on_command(self, name, data):
        self.callbacks_served += 1
        arrival = time.monotonic()
        fast = self.command_wire.decode(data)  # our controllers' layout
        if fast is not None:
            values = fast[1][0]
        else:  # another publisher's: the full deserializer, None for malformed bytes
            msg = wire.deserialize(data, Float64MultiArray)
            values = None if msg is None else msg.data
        reason = self.supervisor.offer(name, values, self.step, arrival)
        if reason:
            self.rejects(contract.commands_topic(name), reason)
            if values is None:
                return  # bytes that are no message are no answer either
        self.replies.setdefault(name, set()).add('commands')
        self.silent_since.pop(name, None)
        if self.tick_due and name == self.active:
            self._tick()  # the step's answer is in: the loop is idle until the next step
        if reason is None:  # only valid commands reach the bag, as the integrator
            self._record_raw(contract.commands_topic(name), contract.ARRAY_TYPE, data,
                             self.step)

    def _on_controller_state(self, name, data):
        self.callbacks_served += 1
        topic = contract.state_topic(name)
        layout = self.internals_wires.get(name)
        fast = layout.decode(data) if layout is not None else None
        if fast is not None:
            problem = contract.array_problem(fast[1][0])
        else:
            msg = wire.deserialize(data, Float64MultiArray)
            if msg is None:
                return self.rejects(topic, 'not a Float64MultiArray')
            labels = [dim.label for dim in msg.layout.dim]
            problem = contract.array_problem(msg.data, labels=labels)
            if problem is None and layout is None:
                self.internals_wires[name] = wire.float_array(len(msg.data), labels)
        if problem:
            return self.rejects(topic, problem)
        self.replies.setdefault(name, set()).add('state')
        self._record_raw(topic, contract.ARRAY_TYPE, data, self.step)

    def _on_reference(self, data):
        self.callbacks_served += 1
        fast = self.reference_wire.decode(data)
        if fast is not None:
            t_ns, arrays = fast
            problem = contract.reference_problem(self.names, *arrays)
        else:
            msg = wire.deserialize(data, JointTrajectory)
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
        step = int(round(t_ns / (self.config.dt * 1e9)))
        # a nudged step may bring a second copy; points past the run's end are not part of it
        if self.reference_seen < step < self._total_steps():
            self._record_raw(contract.REFERENCE, contract.TRAJECTORY_TYPE, data, step)
            self.reference_seen = step

    # recording ----------------------------------------------------------------------------
    def _t_ns(self, step):
        return int(round(step * self.config.dt * 1e9))

    def _clock_message(self, step) -> Clock:
        return Clock(clock=stamp_of(self._t_ns(step)))

    def _record(self, topic, msg, step):
        if self.bag is not None:
            self._record_raw(topic, _msgtype(msg), serialize_message(msg), step)

    def _record_raw(self, topic, msgtype, data, step):
        if self.bag is not None and step >= 0:
            self.bag.write_raw(topic, msgtype, self._t_ns(step), bytes(data))

    # stepping -----------------------------------------------------------------------------
    def _expected_peers(self):
        """Return the controllers the lockstep barrier waits for: the active and the live ones."""
        now = time.monotonic()
        if now - self._graph_checked > 0.25:  # graph queries cost more than a whole step
            self._live = {name for name in self.controller_names
                          if self.count_publishers(contract.commands_topic(name)) > 0}
            self._stateful.update(name for name in self._live if name not in self._stateful
                                  and self.count_publishers(contract.state_topic(name)) > 0)
            self._reference_live = self.count_publishers(contract.REFERENCE) > 0
            self._graph_checked = now
        peers = {name for name in self._live if name not in self.silent_since}
        peers.add(self.active)
        return peers

    def _check_publishers(self):
        """Once per GRAPH_CHECK_PERIOD, count the publishers of the active command topic."""
        now = time.monotonic()
        if self.active == 'none' or now - self._publishers_checked < GRAPH_CHECK_PERIOD:
            return
        self._publishers_checked = now
        count = self.count_publishers(contract.commands_topic(self.active))
        if self.supervisor.observe_publishers(count):
            self.get_logger().warn(f'{count} publishers on '
                                   f'{contract.commands_topic(self.active)}: commands from '
                                   'all of them are applied', throttle_duration_sec=10.0)

    def _state_bytes(self, effort) -> bytes:
        t_ns = self._t_ns(self.step)
        x = self.integrator.state.tolist()
        return self.state_wire.encode(t_ns, x[:self.n_joints], x[self.n_joints:], effort)

    def _publish_state(self) -> bytes:
        data = self._state_bytes(self.previous_effort)
        self.replies = {}
        self.published_at = time.monotonic()
        self.state_pub.publish(data)  # first: it is on the loop's critical path, /clock is not
        if self.lockstep:
            if self.step % self.clock_every == 0:
                self._tick()
        else:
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

    def wait_for_peers(self, executor):
        """
        In lockstep, wait until the active controller and the reference are discovered.

        Also until every controller has matched the latched active-controller topic,
        so that each knows from the first step whether it is in the loop.
        """
        if not self.lockstep or self.active == 'none':
            return
        start = time.monotonic()
        while not self.stop_requested:
            # the package's controllers follow the active-controller topic; others need not
            controllers = sum(self.count_publishers(contract.commands_topic(name)) > 0
                              for name in self.builtin_names)
            missing = [what for what, ready in (
                (f'a publisher of {contract.commands_topic(self.active)}',
                 self.count_publishers(contract.commands_topic(self.active)) > 0),
                (f'a publisher of {contract.REFERENCE}',
                 self.count_publishers(contract.REFERENCE) > 0),
                (f'a subscriber of {contract.JOINT_STATES}',
                 self.count_subscribers(contract.JOINT_STATES) > 0),
                (f'a subscriber of {contract.CLOCK}', self.count_subscribers(contract.CLOCK) > 0),
                ('every controller on the active-controller topic',
                 self.active_pub.get_subscription_count() >= controllers)) if not ready]
            if not missing:
                return
            waited = time.monotonic() - start
            if waited > self.config.run['peer_timeout']:
                raise PeerTimeout(f'no peers after {waited:.1f} s (peer_timeout): missing '
                                  f'{", ".join(missing)}')
            if waited > 5.0:
                self.get_logger().info(f'waiting for {", ".join(missing)}',
                                       throttle_duration_sec=10.0)
            executor.spin_once(timeout_sec=0.05)

    def _answered(self, name) -> bool:
        """Whether ``name`` answered this step: command, and internals it sends if recording."""
        needed = {'commands', 'state'} if self.bag is not None and name in self._stateful \
            else {'commands'}
        return needed <= self.replies.get(name, set())

    def _barrier_done(self, peers, wait_reference):
        if wait_reference and self.reference_seen < self.step:
            return False
        # peers other than the active controller are waited for only when recording
        return all(self._answered(name) for name in peers)

    def _wait_lockstep(self, executor, state_data):
        # without a recording only the active controller's answer matters
        peers = self._expected_peers() if self.bag is not None else {self.active}
        peers.discard('none')
        wait_reference = self.bag is not None and self._reference_live
        start = time.monotonic()
        warned = False
        nudged = start
        while not self.stop_requested and not self._barrier_done(peers, wait_reference):
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            waited = now - start
            if now - nudged > 0.5:
                # a peer that matched just after the publication missed it, or held it while
                # it was not needed: send it again (controllers answer each stamp once, so
                # this cannot double a command)
                self._nudge(state_data)
                nudged = now
            if waited > PEER_TIMEOUT:
                for name in list(peers):
                    if name != self.active and not self._answered(name):
                        self.silent_since[name] = self.step
                        peers.discard(name)
                        self.get_logger().warn(f'{name} stopped answering; no longer waited for')
                if wait_reference and self.reference_seen < self.step:
                    wait_reference = False
                    self.get_logger().warn('no reference for this step; not waiting for it')
                if not warned and not self._answered(self.active):
                    self.get_logger().warn(f'waiting for {self.active} to answer step '
                                           f'{self.step}', throttle_duration_sec=5.0)
                    warned = True
            # a controller killed between its command and its internals answered half
            if waited > self.config.run['peer_timeout'] and not self._answered(self.active):
                silent = '' if self.reference_seen >= self.step or not wait_reference else \
                    '; no reference for this step either'
                raise PeerTimeout(f'{self.active} has not answered step {self.step} for '
                                  f'{waited:.1f} s (peer_timeout){silent}')

    def _spin_until(self, executor, deadline):
        """Serve callbacks until ``deadline``, and at least everything already waiting."""
        waited = False
        while not self.stop_requested:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            executor.spin_once(timeout_sec=remaining)
            waited = True
        # behind schedule the loop above does nothing: still take what has arrived (a
        # zero-timeout wait costs a step's worth, so not when the loop above has waited)
        while not self.stop_requested and not waited:
            before = self.callbacks_served
            executor.spin_once(timeout_sec=0.0)
            if self.callbacks_served == before:
                break

    def run(self, executor) -> int:
        """Step until ``duration`` (0: until stopped); return the process exit code."""
        run = self.config.run
        rtf = run['real_time_factor']
        period = self.config.dt / rtf if rtf > 0 else 0.0
        if not self.lockstep and period == 0.0:
            self.get_logger().error('realtime mode needs real_time_factor > 0')
            return 2
        code = 0
        try:
            self.wait_for_peers(executor)
            next_tick = self.started_at = time.monotonic()
            while not self.stop_requested:
                if self.integrator.step_index >= self._total_steps():
                    break
                if self.pending_switch and self.pending_switch != self.active:
                    self.active = self.pending_switch
                    self.step = self.integrator.step_index
                    self._announce_controller()
                self.pending_switch = None
                self._check_publishers()
                self.step = self.integrator.step_index
                state_data = self._publish_state()
                next_tick += period
                if not self.lockstep and time.monotonic() > next_tick + 10 * period:
                    self.get_logger().warn('falling behind real time; skipping ahead',
                                           throttle_duration_sec=5.0)
                    next_tick = time.monotonic() + period
                if self.lockstep:
                    self._wait_lockstep(executor, state_data)
                    if period:
                        self._spin_until(executor, next_tick)
                else:
                    self._spin_until(executor, next_tick)
                if self.tick_due:
                    self._tick()
                if self.stop_requested:
                    break
                controller = None if self.active == 'none' else self.active
                trips = self.supervisor.watchdog_trips
                effort, stats = self.supervisor.decide(controller, self.step, self.published_at)
                if self.supervisor.watchdog_trips > trips:
                    self.get_logger().warn(f'watchdog: no command from {controller} for '
                                           f'{self.supervisor.watchdog_periods} periods; '
                                           'applying zero effort')
                applied = self.integrator.saturate(effort)
                joint_effort = contract.recorded_effort(applied.tolist(), self.n_joints)
                # a step is recorded when complete, so an interrupted one leaves no half
                if self.bag is not None:
                    if self.tick_step == self.step:
                        self._record(contract.CLOCK, self._clock_message(self.step), self.step)
                    self._record_raw(contract.JOINT_STATES, contract.JOINT_STATE_TYPE,
                                     self._state_bytes(joint_effort), self.step)
                if self.bag is not None or self.stats_pub.get_subscription_count() > 0:
                    stats_msg = labelled_array(stats, STAT_LABELS)
                    self.stats_pub.publish(stats_msg)
                    self._record(self.stats_topic, stats_msg, self.step)
                self.previous_effort = joint_effort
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
                                      sum(self.rejects.counts.values()))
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
        if s.most_publishers > 1:
            text += f'; up to {s.most_publishers} publishers on the active command topic'
        others = self.rejects.summary()
        if others:
            text += f'; rejected messages: {others}'
        return text

    def close(self):
        """Close the bag (idempotent), so an interrupted run leaves a readable one."""
        bag, self.bag = self.bag, None
        if bag is not None:
            try:
                if not bag.close():
                    return  # dropped after a failed write, which was reported
            except BagWriteError as error:
                self.get_logger().error(str(error))
                return
            self.get_logger().info(f'bag closed: {bag.path} '
                                   f'({sum(bag.counts.values())} messages)')


def _msgtype(msg) -> str:
    module = type(msg).__module__.split('.')[0]
    return f'{module}/msg/{type(msg).__name__}'
