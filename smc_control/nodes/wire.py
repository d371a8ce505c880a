"""
The loop's per-step messages encoded and decoded by byte offset.

Converting a message between Python and C costs rclpy 10 to 40 us each way
(measured: a JointState take 35 us, raw 13 us), several times per control
step.  Within a run the strings and array lengths of the per-step messages
stay fixed (joint names, one effort per input), so a :class:`FixedMessage`
serializes one template message of the bag contract once and locates its
stamp and float64 arrays with the bag reader's CDR walker
(:mod:`smc_control.bag.cdr`).  ``encode``
writes the numbers into a copy of the template's bytes; ``decode`` reads
them from a received message whose every other byte (the "skeleton": names,
lengths, padding) equals the template's, and returns None for any other
message, so that the caller falls back to rclpy's deserializer: the fast path
never changes what is read.  (rclpy's own serializer leaves its alignment
padding unset, so messages from other publishers usually take the fallback,
:func:`deserialize`, which returns None for bytes that are no message.)
"""

import math
import struct
import time
from typing import Optional, Sequence, Tuple

from rclpy.serialization import deserialize_message

from ..bag import cdr, contract

_STAMP = struct.Struct('<iI')
_HEADER = 4  # CDR encapsulation header before the payload the walker's offsets count from


class FixedMessage:
    """Encode and decode one message layout: a template's fixed strings, new numbers."""

    def __init__(self, template, fields: Sequence[str]):
        """Serialize ``template`` (a ``bag.contract`` message) and locate the ``fields``."""
        self.template = bytes(contract.serialize(template))
        layout = cdr.walk(self.template, cdr.LAYOUTS[template.__msgtype__])
        self.stamp_at = _HEADER + layout.stamps['stamp'] if 'stamp' in layout.stamps else None
        self.arrays = []
        numeric = [] if self.stamp_at is None else [(self.stamp_at, self.stamp_at + 8)]
        for name in fields:
            offset, count = layout.doubles[name]
            self.arrays.append((_HEADER + offset, struct.Struct(f'<{count}d')))
            numeric.append((_HEADER + offset, _HEADER + offset + 8 * count))
        self.skeleton = []
        start = 0
        for begin, end in sorted(numeric):
            if begin > start:
                self.skeleton.append((start, begin))
            start = end
        if start < len(self.template):
            self.skeleton.append((start, len(self.template)))

    def encode(self, t_ns: Optional[int], *arrays) -> bytes:
        """Return the CDR bytes of the template with this stamp and these arrays."""
        buffer = bytearray(self.template)
        if self.stamp_at is not None:
            _STAMP.pack_into(buffer, self.stamp_at, *contract.split_ns(t_ns))
        for (offset, layout), values in zip(self.arrays, arrays):
            layout.pack_into(buffer, offset, *values)
        return bytes(buffer)

    def decode(self, data: bytes) -> Optional[Tuple[Optional[int], list]]:
        """Return (stamp_ns, [array tuple per field]), or None if ``data`` is another layout."""
        template = self.template
        if len(data) != len(template):
            return None
        for start, end in self.skeleton:
            if data[start:end] != template[start:end]:
                return None
        stamp = None
        if self.stamp_at is not None:
            sec, nanosec = _STAMP.unpack_from(data, self.stamp_at)
            stamp = contract.ns_of(sec, nanosec)
        return stamp, [layout.unpack_from(data, offset) for offset, layout in self.arrays]


def joint_states(names: Sequence[str]) -> FixedMessage:
    """Return the /joint_states layout of these joints (position, velocity, effort)."""
    zeros = [0.0] * len(names)
    return FixedMessage(contract.joint_state(0, names, zeros, zeros, zeros),
                        ('position', 'velocity', 'effort'))


def reference(names: Sequence[str]) -> FixedMessage:
    """Return the /reference layout of these joints (one point, no effort)."""
    zeros = [0.0] * len(names)
    return FixedMessage(contract.trajectory(0, names, zeros, zeros, zeros),
                        ('points.0.positions', 'points.0.velocities', 'points.0.accelerations'))


def float_array(n: int, labels: Sequence[str] = ()) -> FixedMessage:
    """Return a Float64MultiArray layout of n values: commands, or labelled internals."""
    return FixedMessage(contract.float_array([0.0] * n, labels), ('data',))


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
