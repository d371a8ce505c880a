"""
Publishers and subscriptions without rclpy's default QoS-event handlers, by relative names.

The bag contract names its topics absolutely (``/joint_states``), as a bag of one
robot records them; on the graph every node uses them relative to its namespace
(:func:`relative`), so ``-r __ns:=/r1`` or launch's ``PushRosNamespace`` moves a whole
loop, and two robots share a domain.

rclpy attaches an incompatible-QoS event handler to every endpoint by
default; each one is a waitable the executor rebuilds into its wait set on
every spin, which dominated a 1 kHz loop's time (profiled: about half of each
step).  The loop's QoS is fixed and matched by construction, so the nodes use
these helpers instead.
"""

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: every per-step topic: reliable, deep enough that lockstep never drops
STEP_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: latched topics (active controller, run configuration)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def relative(name: str) -> str:
    """Return a contract topic or service name relative to the node's namespace."""
    return name.lstrip('/')


def publisher(node, msg_type, topic, qos=STEP_QOS):
    """Create a publisher of ``topic`` (a contract name, taken relative) with no event handlers."""
    return node.create_publisher(msg_type, relative(topic), qos,
                                 event_callbacks=PublisherEventCallbacks(
                                     use_default_callbacks=False))


def subscription(node, msg_type, topic, callback, qos=STEP_QOS, raw=False, absolute=False):
    """Create a subscription of ``topic`` (relative unless ``absolute``), no event handlers."""
    return node.create_subscription(
        msg_type, topic if absolute else relative(topic), callback, qos, raw=raw,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
