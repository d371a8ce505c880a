"""
The bag contract's per-step messages encoded and decoded by byte offset.

Within a run the strings and array lengths of the per-step messages stay
fixed (joint names, one effort per input), so a :class:`FixedMessage`
serializes one template message of the bag contract once and locates its
stamp and float64 arrays with the bag reader's CDR walker (:mod:`cdr`).
``encode`` writes the numbers into a copy of the template's bytes: the bytes
the typestore's serializer gives for the same message, at a fraction of its
cost (the offline bag writer and the nodes use it).  ``decode`` reads them
from a received message whose every other byte (the "skeleton": names,
lengths, padding) equals the template's, and returns None for any other
message, so that the caller falls back to a full deserializer: the fast path
never changes what is read.
"""

import struct
from typing import Optional, Sequence, Tuple

from . import cdr, contract

_STAMP = struct.Struct('<iI')
_BLOCK = struct.Struct('<7d')  # a transform: translation x, y, z; rotation x, y, z, w
_HEADER = 4  # CDR encapsulation header before the payload the walker's offsets count from


class FixedMessage:
    """Encode and decode one message layout: a template's fixed strings, new numbers."""

    def __init__(self, template, fields: Sequence[str], stamp: str = 'stamp'):
        """Serialize ``template`` (a ``bag.contract`` message); locate ``stamp`` and ``fields``."""
        self.template = bytes(contract.serialize(template))
        layout = cdr.walk(self.template, cdr.LAYOUTS[template.__msgtype__])
        self.stamp_at = _HEADER + layout.stamps[stamp] if stamp in layout.stamps else None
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


def joint_commands(names: Sequence[str]) -> FixedMessage:
    """Return the stamped command layout of these actuated joints (effort only)."""
    return FixedMessage(contract.joint_command(0, names, [0.0] * len(names)), ('effort',))


def reference(names: Sequence[str]) -> FixedMessage:
    """Return the /reference layout of these joints (one point, no effort)."""
    zeros = [0.0] * len(names)
    return FixedMessage(contract.trajectory(0, names, zeros, zeros, zeros),
                        ('points.0.positions', 'points.0.velocities', 'points.0.accelerations'))


def float_array(n: int, labels: Sequence[str] = ()) -> FixedMessage:
    """Return a Float64MultiArray layout of n values: commands, or labelled internals."""
    return FixedMessage(contract.float_array([0.0] * n, labels), ('data',))


def clock() -> FixedMessage:
    """Return the /clock layout (a stamp and nothing else)."""
    return FixedMessage(contract.clock(0), (), stamp='clock')


class TransformsMessage:
    """
    The tf2_msgs/TFMessage of one set of frames: a stamp and 7 numbers per transform.

    The frame names are fixed by the robot, so, as :class:`FixedMessage`, the
    message is a template's bytes with new numbers: each transform's stamp and
    its translation and rotation (x, y, z; quaternion x, y, z, w).
    """

    def __init__(self, pairs: Sequence[Tuple[str, str]]):
        """Lay out the message of ``pairs``: (parent frame, child frame) of each transform."""
        frames = [(parent, child, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
                  for parent, child in pairs]
        self.template = bytes(contract.serialize(contract.transforms(0, frames)))
        layout = cdr.walk(self.template, cdr.LAYOUTS[contract.TF_TYPE])
        self.stamps = [_HEADER + layout.stamps[f'transforms.{i}.stamp'] for i in range(len(pairs))]
        self.blocks = [_HEADER + layout.doubles[f'transforms.{i}.transform'][0]
                       for i in range(len(pairs))]

    def encode(self, t_ns: int, values: Sequence[Sequence[float]]) -> bytes:
        """Return the CDR bytes at ``t_ns`` with ``values``: 7 numbers per transform."""
        buffer = bytearray(self.template)
        stamp = contract.split_ns(t_ns)
        for stamp_at, block_at, numbers in zip(self.stamps, self.blocks, values):
            _STAMP.pack_into(buffer, stamp_at, *stamp)
            _BLOCK.pack_into(buffer, block_at, *numbers)
        return bytes(buffer)
