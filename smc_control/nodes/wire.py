"""
What the nodes add to the byte-offset messages of ``bag.fixed``: rclpy's fallback, reject counts.

Converting a message between Python and C costs rclpy 10 to 40 us each way
(measured: a JointState take 35 us, raw 13 us), several times per control
step, so the nodes send and read their per-step messages through
``bag.fixed.FixedMessage``.  A message its fast path does not fit (rclpy's own
serializer leaves its alignment padding unset, so messages from other
publishers usually do not) takes :func:`deserialize`, rclpy's deserializer,
which returns None for bytes that are no message.
"""

import math
import time

from rclpy.serialization import deserialize_message

from ..bag import cdr


class Rejects:
    """Count the messages a node refuses, per topic, and warn (once a second per topic)."""

    def __init__(self, logger, interval: float = 1.0):
        """Warn through ``logger``, at most once every ``interval`` seconds per topic."""
        self.logger = logger
        self.interval = interval
        self.counts = {}
        self._warned = {}

    def __call__(self, topic: str, reason: str) -> None:
        """Count one refused message on ``topic`` and say why."""
        count = self.counts[topic] = self.counts.get(topic, 0) + 1
        now = time.monotonic()
        if now - self._warned.get(topic, -math.inf) >= self.interval:
            self._warned[topic] = now
            self.logger.warn(f'rejected a message on {topic}: {reason} ({count} so far on '
                             'this topic); it is neither used nor recorded')

    def summary(self) -> str:
        """Return ``topic: count`` for every topic with a refused message."""
        return ', '.join(f'{topic}: {count}' for topic, count in sorted(self.counts.items()))


def type_name(msg_type) -> str:
    """Return the ROS name of an rclpy message class: ``std_msgs/msg/Float64MultiArray``."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


def take(data: bytes, msg_type):
    """
    Return (the rclpy message ``data`` holds or None if it is no ``msg_type``, its bytes).

    The contract's types must also be well-formed as the bag's later readers
    check them (``cdr.checked``), which is stricter than rclpy: what a node
    takes, it may record, as the bytes returned (the message without what
    follows it).
    """
    name = type_name(msg_type)
    if name in cdr.LAYOUTS:
        problem, data = cdr.checked(data, name)
        if problem:
            return None, data
    try:
        return deserialize_message(data, msg_type), data
    except Exception:  # rclpy raises bare RuntimeErrors, among others, for malformed bytes
        return None, data


def deserialize(data: bytes, msg_type):
    """Return the rclpy message ``data`` holds, or None if it is no ``msg_type`` (:func:`take`)."""
    return take(data, msg_type)[0]
