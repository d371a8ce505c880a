"""
Recorder node: writes every contract topic of any run to a new rosbag2 MCAP bag.

``recorder --ros-args -p bag:=DIR`` subscribes to the contract topics as they
appear (``/joint_states``, ``/reference``, ``/clock``, ``/run_config``,
``/robot_description``, ``/tf``, ``/tf_static``, and
every ``*/commands``, ``*/state``, ``*/active_controller``, ``*/loop_stats``),
stores their serialized bytes with log time = simulation time (the header
stamp where there is one, else the latest /clock), and closes the bag on
SIGINT or SIGTERM.  A controller's stamped commands (``*/joint_commands``,
``contract.joint_commands_topic``) are recorded as the bag contract has
every command: a Float64MultiArray on ``*/commands``, in the joint order of
/joint_states, at the stamp of the state they answer.  The live
/joint_states carries the effort of the previous step (see ``plant_node``);
the recorder writes each JointState when the next one arrives, with the
effort that message reports, so the bag follows the contract: the effort
applied over the step starting at the stamp.

Namespaces.  The recorder records its own namespace's topics (``-r __ns:=/r1``
records the loop of the plant in ``/r1``), under the names the bag contract
gives them (``/joint_states``): a bag holds one robot's run.

Every message is decoded and checked against the contract's rules before it
is recorded; a topic is recorded only with the type the contract gives it.
What fails is counted, warned about and left out of the bag.  The bag is
written as ``DIR.partial`` and renamed when closed (``smc_control recover``
rebuilds one from a recorder that was killed).

It publishes the stamp of each state it receives on ``/recorder/progress``
(rosgraph_msgs/Clock), so that a lockstep plant started with
``wait_for_recorder`` never runs ahead of it.  That publisher appears only
once the recorder's subscriptions to the loop's stamped topics have matched
every publisher the graph shows (``ready``), and the plant starts only then:
seeing the recorder subscribed was not enough, the reference's publisher
matched it some steps later.  That is the recorder's side of each match;
the writers wait for theirs (``barrier.wait_to_reach_recorder``).  States
and reference points lost in transit (gaps in their stamps, in realtime) are
counted and reported at the end, beside those kept; one that repeats a stamp
already kept (a lockstep plant nudging a stalled step sends it again) is
counted and left out.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory

from . import wire
from .barrier import RECORDER, RECORDER_PROGRESS
from .endpoints import LATCHED_QOS, publisher, relative, STEP_QOS, subscription
from .live_bag import LiveBag
from .process import spin_nodes
from .ros_params import DeclaredParams
from .. import safe_yaml
from ..bag import contract, fixed
from ..outputs import WriteFailed
from ..parameters import Param

TYPES = {contract.JOINT_STATE_TYPE: JointState, contract.TRAJECTORY_TYPE: JointTrajectory,
         contract.ARRAY_TYPE: Float64MultiArray, contract.CLOCK_TYPE: Clock,
         contract.STRING_TYPE: String, contract.DIAGNOSTICS_TYPE: DiagnosticArray,
         contract.TF_TYPE: TFMessage}
SUFFIXES = ('/commands', '/state', '/active_controller', '/loop_stats')
#: stamped commands: recorded on the ``*/commands`` of the same controller
STAMPED = '/joint_commands'
#: stamped commands held until their state arrives (a recorder behind the loop)
MAX_EARLY = 1000
#: the topics a lockstep plant needs recorded from its first step, besides every controller's
LOOP = (contract.JOINT_STATES, contract.REFERENCE, contract.CLOCK)
FIXED = (contract.JOINT_STATES, contract.REFERENCE, contract.CLOCK, contract.RUN_CONFIG,
         contract.DIAGNOSTICS, contract.ROBOT_DESCRIPTION, contract.TF, contract.TF_STATIC)


class RecorderNode(Node):
    """Record contract topics."""

    def __init__(self, **node_kwargs):
        """Open the bag and start looking for topics."""
        super().__init__(RECORDER, **node_kwargs)
        values = DeclaredParams(self).declare((
            Param('bag', '', 'new bag directory to record to', read_only=True),))
        if not values['bag']:
            raise ValueError('set the bag directory: recorder --ros-args -p bag:=DIR')
        self.bag = LiveBag(values['bag'], self.get_logger())
        self.rejects = wire.Rejects(self.get_logger())
        self.clock_ns = 0
        self.held = None
        #: the run's control period [ns] once /run_config says it, the shortest gap until then
        self.period_ns = self.shortest_gap = None
        self.unattributed = 0
        #: per stamped topic: states or points kept, lost in transit, repeated, the last stamp
        self.kept, self.lost, self.repeated, self.last_stamp = {}, {}, {}, {}
        self.progress_pub = None  # created once ready()
        #: stamped commands received before their state: (stamp, topic, bag topic, message)
        self.early = []
        self.progress_wire = fixed.clock()  # a message a step: the template's bytes, restamped
        self.subscribed, self.mistyped = {}, set()
        self._discover()
        self.create_timer(0.2, self._discover)
        self._readiness = self.create_timer(0.02, self._announce_when_ready)

    def ready(self) -> bool:
        """
        Whether the loop's topics and a controller's commands are matched to a publisher.

        And every stamped topic to all the publishers the graph shows (a topic
        may have none: the plant subscribes to every controller's commands).
        """
        matched = {topic: sub.get_publisher_count() for topic, sub in self.subscribed.items()
                   if topic in LOOP or topic.endswith(('/commands', '/state', STAMPED))}
        return (all(matched.get(topic, 0) > 0 for topic in LOOP)
                and any(count > 0 for topic, count in matched.items()
                        if topic.endswith(('/commands', STAMPED)))
                and all(count >= self.count_publishers(relative(topic))
                        for topic, count in matched.items()))

    def _announce_when_ready(self):
        if self.ready():
            self._readiness.cancel()
            self.progress_pub = publisher(self, Clock, RECORDER_PROGRESS)

    def _contract_name(self, topic: str):
        """Return the contract name of a graph topic in this node's namespace, or None."""
        namespace = self.get_namespace().rstrip('/')
        if not topic.startswith(namespace + '/'):
            return None
        return topic[len(namespace):]

    def _discover(self):
        for graph_topic, types in self.get_topic_names_and_types():
            topic = self._contract_name(graph_topic)
            if topic is None or topic in self.subscribed or not (
                    topic in FIXED or topic.endswith(SUFFIXES + (STAMPED,))):
                continue
            stamped = topic.endswith(STAMPED)
            msgtype = contract.JOINT_STATE_TYPE if stamped else contract.topic_type(topic)
            if msgtype not in types:
                if topic not in self.mistyped:
                    self.mistyped.add(topic)
                    self.get_logger().warn(f'{topic} is offered as {", ".join(types)}; the '
                                           f'contract says {msgtype}: not recorded')
                continue
            offers = self.get_publishers_info_by_topic(graph_topic)
            qos = LATCHED_QOS if contract.latched(topic) else STEP_QOS
            if stamped:
                recorded = topic[:-len(STAMPED)] + '/commands'
                callback = (lambda data, t=topic, r=recorded: self._on_stamped(t, r, data))
            else:
                recorded = topic
                callback = (lambda data, t=topic, m=msgtype: self._on(t, m, data))
            self.subscribed[topic] = subscription(self, TYPES[msgtype], topic, callback, qos,
                                                  raw=True)
            # as rosbag2 does: the bag keeps the QoS each publisher offers
            self.bag.offer(recorded, [bag_qos(info.qos_profile) for info in offers])

    def _on(self, topic, msgtype, data):
        if self.bag is None:
            return
        msg, data = wire.take(data, TYPES[msgtype])  # data: as every decoder reads it
        problem = (f'not a {msgtype}' if msg is None  # such bytes make a bag unreadable
                   else _problem(msgtype, msg))
        if problem:
            return self.rejects(topic, problem)
        if msgtype == contract.CLOCK_TYPE:
            self.clock_ns = contract.stamp_ns(msg.clock)
            self.bag.write_raw(topic, msgtype, self.clock_ns, data)
        elif msgtype == contract.JOINT_STATE_TYPE:
            t_ns = contract.stamp_ns(msg.header.stamp)
            if self.progress_pub is not None:
                self.progress_pub.publish(self.progress_wire.encode(t_ns))
            if not self._keep(topic, t_ns):
                return
            if self.held is not None:  # contract.recorded_effort: the next live one has it
                if self._next_step(self.held, msg):
                    self.held.effort = msg.effort
                    self.bag.write(topic, contract.stamp_ns(self.held.header.stamp), self.held)
                else:  # the state in between was lost: the effort of the held one is unknown
                    self.unattributed += 1
            self.held = msg
            if self.early:
                self._write_answered()
        elif msgtype == contract.TRAJECTORY_TYPE:
            t_ns = contract.stamp_ns(msg.header.stamp)
            if self._keep(topic, t_ns):
                self.bag.write_raw(topic, msgtype, t_ns, data)
        elif msgtype == contract.TF_TYPE:  # at its transforms' stamp, as the plant records it
            t_ns = contract.stamp_ns(msg.transforms[0].header.stamp) if msg.transforms else 0
            self.bag.write_raw(topic, msgtype, t_ns, data)
        else:
            if topic == contract.RUN_CONFIG:
                self.period_ns = _period_ns(msg.data) or self.period_ns
            self.bag.write_raw(topic, msgtype, self.clock_ns, data)

    def _on_stamped(self, topic, recorded, data):
        """Record a stamped command on ``recorded`` (``*/commands``) at its state's stamp."""
        if self.bag is None:
            return
        msg = wire.deserialize(data, JointState)
        problem = 'not a JointState' if msg is None else (
            contract.joint_command_problem(msg.name, msg.effort)
            or contract.stamp_problem(msg.header.stamp))
        if problem:
            return self.rejects(topic, problem)
        self.early.append((contract.stamp_ns(msg.header.stamp), topic, recorded, msg))
        if len(self.early) > MAX_EARLY:  # answers to states that never come: not kept
            self._unanswered(*self.early.pop(0)[:2])
        self._write_answered()

    def _unanswered(self, t_ns, topic):
        """Reject a stamped command whose state never came."""
        self.rejects(topic, f'stamp {t_ns * 1e-9:.9f} s: no such state received')

    def _write_answered(self):
        """
        Record the stamped commands whose state has been received, in its joint order.

        A command answers a state, so it waits here for that state, which a
        recorder behind the loop receives after it; one that names other
        joints than the state is rejected.
        """
        newest = self.last_stamp.get(contract.JOINT_STATES)
        if newest is None or self.held is None:
            return
        waiting = []
        for entry in self.early:
            t_ns, topic, recorded, msg = entry
            if t_ns > newest:
                waiting.append(entry)
                continue
            names = list(msg.name)
            joints = [joint for joint in self.held.name if joint in names]
            if len(joints) != len(names):
                self.rejects(topic, f"joints {names[:20]} are not all the state's")
            elif self._keep(topic, t_ns):  # a resent answer is recorded once
                effort = [float(msg.effort[names.index(joint)]) for joint in joints]
                self.bag.write(recorded, t_ns, Float64MultiArray(data=effort))
        self.early = waiting

    def _keep(self, topic, t_ns) -> bool:
        """
        Count a stamped message; say whether it is kept (not a repeat of one kept already).

        A kept one also counts the steps lost since the last of its topic.  A
        lockstep plant nudging a stalled step sends its state and tick again,
        and the reference node its points: the bag keeps the first of each.
        """
        last = self.last_stamp.get(topic)
        if last is not None and t_ns <= last:
            self.repeated[topic] = self.repeated.get(topic, 0) + 1
            return False
        self.kept[topic] = self.kept.get(topic, 0) + 1
        self.last_stamp[topic] = t_ns
        period = self.period_ns or self.shortest_gap
        if last is not None and period:
            self.lost[topic] = self.lost.get(topic, 0) + max(0, round((t_ns - last) / period) - 1)
        return True

    def counts(self) -> str:
        """Return the kept, lost and repeated counts of the stamped topics, as one sentence."""
        return '; '.join(f'{topic}: {self.kept[topic]} kept, {self.lost.get(topic, 0)} lost '
                         f'in transit, {self.repeated.get(topic, 0)} repeats left out'
                         for topic in sorted(self.kept)) or 'nothing stamped'

    def _next_step(self, held, msg) -> bool:
        """
        Say whether ``msg`` is the state of the step right after ``held``'s.

        Only then does its effort (the one applied over ``held``'s step) belong
        to ``held``.  The period is the run's (``/run_config``), else the
        shortest gap seen between two states.
        """
        gap = contract.stamp_ns(msg.header.stamp) - contract.stamp_ns(held.header.stamp)
        if gap <= 0:
            return False
        if self.period_ns is None:
            self.shortest_gap = gap if self.shortest_gap is None else min(self.shortest_gap, gap)
        period = self.period_ns or self.shortest_gap
        return abs(gap - period) <= 1  # the stamps are k dt rounded to a nanosecond

    def close(self):
        """Write the last held state (with the effort it reports) and close the bag."""
        bag, self.bag = self.bag, None
        if bag is None:
            return
        for t_ns, topic, _, _ in self.early:
            self._unanswered(t_ns, topic)
        held, self.held = self.held, None
        self.get_logger().info(f'recorded {self.counts()}')
        if self.unattributed:
            self.get_logger().warn(
                f'{self.unattributed} states not recorded: the state after each was lost in '
                'transit, and with it the effort applied over its step (the bag says so by '
                'its gaps; a lockstep plant that records its own bag loses none)')
        if held is not None:
            try:
                bag.write(contract.JOINT_STATES, contract.stamp_ns(held.header.stamp), held)
            except WriteFailed as error:  # the partial bag is gone; close says nothing more
                self.get_logger().error(str(error))
        bag.close()


def _period_ns(run_config_text: str):
    """Return the control period [ns] a /run_config text gives, or None."""
    try:
        document = safe_yaml.load(run_config_text, contract.RUN_CONFIG)
        rate = float(document['params']['/**']['ros__parameters']['rate'])
    except (ValueError, TypeError, KeyError):
        return None
    return contract.step_ns(1, 1.0 / rate) if rate > 0 else None


def bag_qos(profile) -> Qos:
    """Return an rclpy QoS profile as the bag records it (rmw's enumerations, sec/nsec)."""
    def duration(value):
        nanoseconds = value.nanoseconds
        return QosTime(sec=nanoseconds // 10**9, nsec=nanoseconds % 10**9)
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               duration(profile.deadline), duration(profile.lifespan),
               QosLiveliness(int(profile.liveliness)),
               duration(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def _problem(msgtype, msg):
    """Return why a decoded message breaks the contract's rules, or None."""
    if msgtype == contract.JOINT_STATE_TYPE:
        return (contract.joint_state_problem(msg.name, msg.position, msg.velocity, msg.effort)
                or contract.stamp_problem(msg.header.stamp))
    if msgtype == contract.TRAJECTORY_TYPE:
        if not msg.points:
            return 'no trajectory point'
        point = msg.points[0]
        return (contract.reference_problem(msg.joint_names, point.positions, point.velocities,
                                           point.accelerations)
                or contract.stamp_problem(msg.header.stamp))
    if msgtype == contract.ARRAY_TYPE:
        return contract.array_problem(msg.data, labels=[dim.label for dim in msg.layout.dim])
    if msgtype == contract.CLOCK_TYPE:
        return contract.stamp_problem(msg.clock)
    if msgtype == contract.DIAGNOSTICS_TYPE:
        return contract.stamp_problem(msg.header.stamp)
    if msgtype == contract.TF_TYPE:
        return contract.transforms_problem(msg.transforms)
    return None


def main(args=None) -> int:
    """Run the ``recorder`` executable."""
    return spin_nodes(sys.argv if args is None else args, lambda _: [RecorderNode()])
