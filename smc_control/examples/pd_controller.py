"""
A controller of your own, swapped into a plant of this package: joint-space PD.

This node uses rclpy and standard messages only, so it is a template for any
controller.  What a plant (``arm_sim``, ``pendulum_sim``...) needs from it:

* subscribe to ``/joint_states`` (sensor_msgs/JointState) and, for a
  reference, ``/reference`` (trajectory_msgs/JointTrajectory, one point per
  state stamp, published ahead of the state);
* answer every JointState with one std_msgs/Float64MultiArray on
  ``/<name>/commands``: one effort per joint in the order of the state's
  names (the ros2_control forward_command_controller convention).

Swap it in with ``switch_controller pd`` (or ``ros2 param set /arm_sim
controller pd``); the plant refuses the name until this node's publisher
exists.  In lockstep the plant waits for each answer, so the node must answer
every state.  Publishing ``/<name>/state`` (internals, labelled in
layout.dim) is optional; if published, a recording keeps it.

The law: tau = kp (q_d - q) + kd (dq_d - dq), per joint.

Run: ``pd_controller --ros-args -p kp:=[400.0,400.0] -p kd:=[40.0,40.0]``
(``-r __node:=NAME`` gives another name, and with it the topic /NAME/commands).
"""

import math
import signal
import sys
import time

# a background job of a non-interactive shell (``pd_controller ... &`` in a script) starts
# with SIGINT ignored, and Python keeps it so: take the default back first, before the
# imports, so that Ctrl-C or ``kill -INT`` ends the node however and whenever it was started
signal.signal(signal.SIGINT, signal.default_int_handler)

import rclpy  # noqa: E402 (after the signal: a SIGINT during the imports must not be lost)
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

#: reference points kept while their state has not come yet
KEEP = 100


def well_formed(names, *arrays) -> bool:
    """Whether each joint is named once and every array has one finite value per joint."""
    return len(set(names)) == len(names) and all(
        len(values) == len(names) and all(math.isfinite(v) for v in values)
        for values in arrays)


def stamp_ns(stamp) -> int:
    """Return a builtin_interfaces/Time in nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class PDController(Node):
    """Joint-space PD control of whatever joints /joint_states names."""

    def __init__(self):
        """Declare the gains, create the publisher and the subscriptions."""
        super().__init__('pd')
        self.kp = self.declare_parameter('kp', [400.0, 400.0]).value
        self.kd = self.declare_parameter('kd', [40.0, 40.0]).value
        self.references = {}  # stamp [ns] -> {joint: (position, velocity)}
        self.rejected = 0
        self.warned_at = {}  # topic -> when a malformed message on it was last reported
        self.commands = self.create_publisher(Float64MultiArray,
                                              f'{self.get_name()}/commands', 10)
        # relative names: the node follows its namespace (-r __ns:=/r1), as the plant does
        self.reference = self.create_subscription(JointTrajectory, 'reference',
                                                  self.on_reference, 10)
        self.states = self.create_subscription(JointState, 'joint_states', self.on_state, 10)

    def reject(self, topic):
        """Count a malformed message and leave it unused; say so at most once a second."""
        self.rejected += 1
        now = time.monotonic()
        # throttled here: rclpy's throttle_duration_sec inspects the caller's stack on every
        # call, even one it suppresses, and a flood of bad messages would take the node's time
        if now - self.warned_at.get(topic, -math.inf) >= 1.0:
            self.warned_at[topic] = now
            self.get_logger().warn(f'ignored a malformed message on {topic} ({self.rejected} '
                                   'so far)')

    def on_reference(self, msg: JointTrajectory):
        """Keep the reference point for its stamp (any node may publish: check it first)."""
        if not msg.points or not well_formed(msg.joint_names, msg.points[0].positions,
                                             msg.points[0].velocities):
            return self.reject(self.reference.topic_name)
        point = msg.points[0]
        self.references[stamp_ns(msg.header.stamp)] = {
            name: (point.positions[i], point.velocities[i])
            for i, name in enumerate(msg.joint_names)}
        while len(self.references) > KEEP:
            del self.references[min(self.references)]

    def on_state(self, msg: JointState):
        """Answer the state with one effort per joint."""
        if not well_formed(msg.name, msg.position, msg.velocity):
            return self.reject(self.states.topic_name)
        t_ns = stamp_ns(msg.header.stamp)
        # the point for this stamp, or the newest one before it
        earlier = [t for t in self.references if t <= t_ns]
        reference = self.references[max(earlier)] if earlier else {}
        efforts = []
        for i, name in enumerate(msg.name):
            q, dq = msg.position[i], msg.velocity[i]
            q_d, dq_d = reference.get(name, (q, 0.0))
            kp = self.kp[min(i, len(self.kp) - 1)]
            kd = self.kd[min(i, len(self.kd) - 1)]
            efforts.append(kp * (q_d - q) + kd * (dq_d - dq))
        if all(math.isfinite(e) for e in efforts):
            self.commands.publish(Float64MultiArray(data=efforts))


def main(args=None) -> int:
    """Spin the node until interrupted."""
    node = None
    try:  # the node is built inside: its publisher is discoverable before its subscriptions
        rclpy.init(args=sys.argv if args is None else args)
        node = PDController()
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
