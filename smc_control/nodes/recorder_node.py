"""
Recorder node: writes every contract topic of any run to a new rosbag2 MCAP bag.

``recorder --ros-args -p bag:=DIR`` subscribes to the contract topics as they
appear (``/joint_states``, ``/reference``, ``/clock``, ``/run_config``, and
every ``*/commands``, ``*/state``, ``*/active_controller``, ``*/loop_stats``),
stores their serialized bytes with log time = simulation time (the header
stamp where there is one, else the latest /clock), and closes the bag on
SIGINT or SIGTERM.  The live /joint_states carries the effort of the previous
step (see ``plant_node``); the recorder writes each JointState when the next
one arrives, with the effort that message reports, so the bag follows the
contract: the effort applied over the step starting at the stamp.
"""

import sys

from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from . import wire
from .endpoints import LATCHED_QOS, STEP_QOS, subscription
from .ros_params import DeclaredParams
from ..bag import contract
from ..bag.writer import BagWriter
from ..parameters import Param

TYPES = {contract.JOINT_STATE_TYPE: JointState, contract.TRAJECTORY_TYPE: JointTrajectory,
         contract.ARRAY_TYPE: Float64MultiArray, contract.CLOCK_TYPE: Clock,
         contract.STRING_TYPE: String}
SUFFIXES = ('/commands', '/state', '/active_controller', '/loop_stats')
FIXED = (contract.JOINT_STATES, contract.REFERENCE, contract.CLOCK, contract.RUN_CONFIG)


class RecorderNode(Node):
    """Record contract topics."""

    def __init__(self, **node_kwargs):
        """Open the bag and start looking for topics."""
        super().__init__('recorder', **node_kwargs)
        values = DeclaredParams(self).declare((
            Param('bag', '', 'new bag directory to record to', read_only=True),))
        if not values['bag']:
            raise ValueError('set the bag directory: recorder --ros-args -p bag:=DIR')
        self.bag = BagWriter(values['bag'])
        self.clock_ns = 0
        self.held = None
        self.subscribed = set()
        self._discover()
        self.create_timer(0.2, self._discover)

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or not (topic in FIXED or topic.endswith(SUFFIXES)):
                continue
            msgtype = types[0]
            if msgtype not in TYPES:
                continue
            latched = topic.endswith('/active_controller') or topic == contract.RUN_CONFIG
            qos = LATCHED_QOS if latched else STEP_QOS
            subscription(self, TYPES[msgtype], topic,
                         lambda data, t=topic, m=msgtype: self._on(t, m, data), qos, raw=True)
            self.subscribed.add(topic)

    def _on(self, topic, msgtype, data):
        if self.bag is None:
            return
        msg = wire.deserialize(data, TYPES[msgtype])
        if msg is None:  # bytes that are no message would make the bag unreadable
            self.get_logger().warn(f'skipped an undecodable message on {topic}',
                                   throttle_duration_sec=1.0)
            return
        if msgtype == contract.CLOCK_TYPE:
            self.clock_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
            self.bag.write_raw(topic, msgtype, self.clock_ns, data)
        elif msgtype == contract.JOINT_STATE_TYPE:
            if self.held is not None:
                self.held.effort = msg.effort
                self._write_state(self.held)
            self.held = msg
        elif msgtype == contract.TRAJECTORY_TYPE:
            t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.bag.write_raw(topic, msgtype, t_ns, data)
        else:
            self.bag.write_raw(topic, msgtype, self.clock_ns, data)

    def _write_state(self, msg):
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.bag.write_raw(contract.JOINT_STATES, contract.JOINT_STATE_TYPE, t_ns,
                           serialize_message(msg))

    def close(self):
        """Write the last held state (with the effort it reports) and close the bag."""
        if self.bag is None:
            return
        if self.held is not None:
            self._write_state(self.held)
            self.held = None
        self.bag.close()
        self.get_logger().info(f'bag closed: {self.bag.path} '
                               f'({sum(self.bag.counts.values())} messages)')
        self.bag = None


def main(args=None) -> int:
    """Run the ``recorder`` executable."""
    from .launch import spin_nodes
    return spin_nodes(sys.argv if args is None else args, lambda _: [RecorderNode()])
