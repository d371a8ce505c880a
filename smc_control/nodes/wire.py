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


def deserialize(data: bytes, msg_type):
    """Return the rclpy message ``data`` holds, or None if it is no ``msg_type``."""
    try:
        return deserialize_message(data, msg_type)
    except Exception:  # rclpy raises bare RuntimeErrors, among others, for malformed bytes
        return None
