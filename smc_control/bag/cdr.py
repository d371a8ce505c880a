"""
Vectorized decoding of fixed-layout CDR messages into numpy arrays.

The contract's messages (JointState, JointTrajectory, Float64MultiArray,
Clock) have a byte layout fixed by their string and sequence lengths, which in
a recording stay the same from message to message.  The first message of a
given size is walked once to find where its stamp and float64 arrays sit;
every message of that size whose remaining ("skeleton") bytes are identical
to it shares the layout, and its numbers are read for all messages at once as
columns of one uint8 matrix.  Messages that differ fall back to the rosbags
deserializer, so the result never depends on the fast path.
"""

from dataclasses import dataclass
import struct
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import contract

#: padding bytes the decoders accept after a message (rosbags: up to 3)
MAX_TRAILING = 3
# Field kinds of the walker: 'time', 'string', 'strings', 'doubles', 'uint32',
# ('float64', n) for n float64 fields in a row (a Vector3 and a Quaternion: 7), and
# ('structs', [fields]) for a sequence of structures.
HEADER = [('stamp', 'time'), ('frame_id', 'string')]
LAYOUTS = {
    'sensor_msgs/msg/JointState': HEADER + [
        ('name', 'strings'), ('position', 'doubles'), ('velocity', 'doubles'),
        ('effort', 'doubles')],
    'trajectory_msgs/msg/JointTrajectory': HEADER + [
        ('joint_names', 'strings'),
        ('points', ('structs', [('positions', 'doubles'), ('velocities', 'doubles'),
                                ('accelerations', 'doubles'), ('effort', 'doubles'),
                                ('time_from_start', 'time')]))],
    'std_msgs/msg/Float64MultiArray': [
        ('dim', ('structs', [('label', 'string'), ('size', 'uint32'), ('stride', 'uint32')])),
        ('data_offset', 'uint32'), ('data', 'doubles')],
    'rosgraph_msgs/msg/Clock': [('clock', 'time')],
    'tf2_msgs/msg/TFMessage': [
        ('transforms', ('structs', HEADER + [('child_frame_id', 'string'),
                                             ('transform', ('float64', 7))]))],
}


@dataclass
class Layout:
    """Where a message's numbers sit: field path -> (offset, count) in the payload."""

    size: int
    doubles: Dict[str, Tuple[int, int]]
    stamps: Dict[str, int]
    strings: Dict[str, List[str]]
    #: where the message ends (header included); the bytes after it are padding
    end: int = 0


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


def walk(data: bytes, fields, strict: bool = False) -> Layout:
    """
    Walk one little-endian CDR message (with its 4-byte encapsulation header).

    ``strict`` also checks what the standard decoders check (``problem``): every
    string NUL-terminated and inside the message.
    """
    payload = memoryview(data)[4:]
    doubles, stamps, strings = {}, {}, {}
    offset = 0

    def uint32(at):
        return struct.unpack_from('<I', payload, at)[0]

    def read_string(at):
        at = _align(at, 4)
        length = uint32(at)
        if strict and (length == 0 or at + 4 + length > len(payload)
                       or payload[at + 3 + length] != 0):
            raise ValueError(f'a string at byte {at + 4} is not NUL-terminated inside the '
                             'message')
        text = bytes(payload[at + 4:at + 4 + max(length - 1, 0)]).decode()
        return text, at + 4 + length

    def visit(fields, offset, prefix):
        for name, kind in fields:
            path = prefix + name
            if kind == 'time':
                offset = _align(offset, 4)
                stamps[path] = offset
                offset += 8
            elif kind == 'uint32':
                offset = _align(offset, 4) + 4
            elif kind == 'string':
                text, offset = read_string(offset)
                strings[path] = [text]
            elif kind == 'strings':
                offset = _align(offset, 4)
                count = uint32(offset)
                offset += 4
                items = []
                for _ in range(count):
                    text, offset = read_string(offset)
                    items.append(text)
                strings[path] = items
            elif isinstance(kind, tuple) and kind[0] == 'float64':
                offset = _align(offset, 8)
                doubles[path] = (offset, kind[1])
                offset += 8 * kind[1]
            elif kind == 'doubles':
                offset = _align(offset, 4)
                count = uint32(offset)
                offset = _align(offset + 4, 8) if count else offset + 4
                doubles[path] = (offset, count)
                offset += 8 * count
            else:
                offset = _align(offset, 4)
                count = uint32(offset)
                offset += 4
                for index in range(count):
                    offset = visit(kind[1], offset, f'{path}.{index}.')
        return offset

    end = visit(fields, offset, '')
    if end > len(payload):
        raise ValueError('message shorter than its layout')
    return Layout(len(data), doubles, stamps, strings, end + 4)


def checked(data: bytes, msgtype: str) -> Tuple[Optional[str], bytes]:
    """
    Return (why ``data`` is no ``msgtype`` the standard decoders read, or None; its bytes).

    rclpy's deserializer takes bytes that rosbags, mcap_ros2 and Foxglove's
    reader refuse (a string without its NUL or past the end, invalid UTF-8);
    what a node records must be readable by all of them, so it must pass this
    too.  Every field of the type is checked, not only those read.  Bytes after
    the message are no problem (Fast DDS leaves 4 to 12 of them after its own
    messages), but rosbags refuses more than 3: the bytes returned for a
    well-formed message stop where it ends, to be recorded as far as it goes.
    One walk of the message gives both.
    """
    if len(data) < 4 or bytes(data[:2]) != b'\x00\x01':
        return 'not little-endian CDR (encapsulation header)', data
    try:
        end = walk(data, LAYOUTS[msgtype], strict=True).end
    except (ValueError, struct.error) as error:  # UnicodeDecodeError is a ValueError
        return f'malformed CDR: {error}', data
    return None, (data if end + MAX_TRAILING >= len(data) else bytes(data[:end]))


def problem(data: bytes, msgtype: str) -> Optional[str]:
    """Return why ``data`` is no ``msgtype`` the standard decoders read, or None (checked)."""
    return checked(data, msgtype)[0]


def exact(data: bytes, msgtype: str) -> bytes:
    """Return a well-formed message without the bytes after it (:func:`checked`)."""
    return checked(data, msgtype)[1]


def decode(raw: Sequence[bytes], msgtype: str, fallback) -> Tuple[np.ndarray, Dict]:
    """
    Decode ``raw`` CDR messages of ``msgtype``.

    Returns (stamps_ns or None, {field path: float array (N, count)}, strings of
    the first message).  ``fallback(data)`` must return the same (stamp_ns,
    {path: values}) for one message; it handles every message the fast path
    cannot take.  An array whose length differs from the first message's (a
    malformed command, say) is left NaN in that row.
    """
    fields = LAYOUTS[msgtype]
    n = len(raw)
    sizes = np.fromiter((len(r) for r in raw), dtype=np.int64, count=n)
    columns: Dict[str, np.ndarray] = {}
    stamps = np.zeros(n, dtype=np.int64)
    done = np.zeros(n, dtype=bool)
    first_strings = {}
    for size in np.unique(sizes):
        rows = np.flatnonzero(sizes == size)
        template = raw[rows[0]]
        if template[:2] != b'\x00\x01':
            continue  # not little-endian CDR: leave to the fallback
        try:
            layout = walk(template, fields)
        except (ValueError, struct.error, UnicodeDecodeError):
            continue
        matrix = np.frombuffer(b''.join([raw[i] for i in rows]), dtype=np.uint8)
        matrix = matrix.reshape(len(rows), int(size))
        numeric = np.zeros(int(size), dtype=bool)
        for offset, count in layout.doubles.values():
            numeric[4 + offset:4 + offset + 8 * count] = True
        for offset in layout.stamps.values():
            numeric[4 + offset:4 + offset + 8] = True
        skeleton = ~numeric
        same = np.all(matrix[:, skeleton] == matrix[0, skeleton], axis=1)
        good = rows[same]
        block = matrix[same]
        if not first_strings:
            first_strings = layout.strings
        done[good] = True
        if not _same_joints(layout.strings, first_strings):
            continue  # other joints than the first message's: rows stay NaN
        permutation = _name_permutation(layout.strings, first_strings)
        for path, (offset, count) in layout.doubles.items():
            values = np.ascontiguousarray(block[:, 4 + offset:4 + offset + 8 * count])
            values = values.view('<f8').reshape(len(good), count)
            if permutation is not None and count == len(permutation):
                values = values[:, permutation]
            if path not in columns:
                columns[path] = np.full((n, count), np.nan)
            if columns[path].shape[1] == count:  # rows of another length stay NaN
                columns[path][good] = values
        main_stamp = min(layout.stamps.values()) if layout.stamps else None
        if main_stamp is not None:
            raw_stamp = np.ascontiguousarray(block[:, 4 + main_stamp:4 + main_stamp + 8])
            sec = raw_stamp[:, :4].copy().view('<i4')[:, 0].astype(np.int64)
            nsec = raw_stamp[:, 4:].copy().view('<u4')[:, 0].astype(np.int64)
            stamps[good] = contract.ns_of(sec, nsec)
    for index in np.flatnonzero(~done):
        stamp_ns, values, strings = fallback(raw[index])
        stamps[index] = stamp_ns
        if not first_strings:
            first_strings = strings
        if not _same_joints(strings, first_strings):
            continue
        permutation = _name_permutation(strings, first_strings)
        for path, row in values.items():
            row = np.asarray(row, dtype=float)
            if permutation is not None and row.size == len(permutation):
                row = row[permutation]
            if path not in columns:
                columns[path] = np.full((n, row.size), np.nan)
            if columns[path].shape[1] == row.size:
                columns[path][index] = row
    return stamps, columns, first_strings


def _same_joints(strings: dict, reference: dict) -> bool:
    """Whether a message names the same joints as the reference message (in any order)."""
    return all(sorted(strings.get(key, ())) == sorted(reference.get(key, ()))
               for key in ('name', 'joint_names'))


def _name_permutation(strings: dict, reference: dict):
    """Return the index order that maps a message's joints onto the reference order."""
    for key in ('name', 'joint_names'):
        mine, theirs = strings.get(key), reference.get(key)
        if mine and theirs and mine != theirs and sorted(mine) == sorted(theirs):
            return [mine.index(name) for name in theirs]
    return None
