"""
A bag recorded by a running node: the plant's ``-p bag:=DIR`` and the recorder's.

A :class:`BagWriter` that flushes once a wall second (what a killed process can
lose), takes rclpy messages as well as serialized bytes, and closes once,
reporting the outcome on the node's log instead of raising.
"""

from rclpy.serialization import serialize_message

from ..bag.writer import BagWriter
from ..outputs import WriteFailed

#: wall seconds between flushes of a live recording (what a killed process can lose)
FLUSH_INTERVAL = 1.0


def message_type(msg) -> str:
    """Return the ROS type name of an rclpy message, e.g. ``std_msgs/msg/String``."""
    module = type(msg).__module__.split('.')[0]
    return f'{module}/msg/{type(msg).__name__}'


class LiveBag:
    """The bag a node records to; every write is at a simulation time in nanoseconds."""

    def __init__(self, path: str, logger):
        """Open a new bag at ``path`` (refused if it exists)."""
        self.writer = BagWriter(path, flush_interval=FLUSH_INTERVAL)
        self.logger = logger

    def write_raw(self, topic: str, msgtype: str, t_ns: int, data) -> None:
        """Write serialized CDR bytes."""
        self.writer.write_raw(topic, msgtype, t_ns, bytes(data))

    def write(self, topic: str, t_ns: int, msg) -> None:
        """Serialize and write an rclpy message."""
        self.writer.write_raw(topic, message_type(msg), t_ns, serialize_message(msg))

    def offer(self, topic: str, profiles) -> None:
        """Record ``topic`` with these offered QoS profiles (see ``BagWriter.offer``)."""
        self.writer.offer(topic, profiles)

    def abort(self) -> None:
        """Drop the bag (a run that never started leaves no bag of nothing)."""
        self.writer.abort()

    def close(self) -> None:
        """Close the bag and log where it is, or why it is not there."""
        try:
            if not self.writer.close():
                return  # dropped after a failed write, which was reported
        except WriteFailed as error:
            self.logger.error(str(error))
            return
        self.logger.info(f'bag closed: {self.writer.path} '
                         f'({sum(self.writer.counts.values())} messages)')
