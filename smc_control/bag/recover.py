"""
Rebuild a readable bag from one cut short, as ``ros2 bag reindex`` does for rosbag2.

A recording killed before it closed (SIGKILL, power loss) leaves
``<bag>.partial`` with an MCAP file that has no summary, no footer and no
metadata.yaml, and whose last chunk may be cut off.  Its records are read in
order up to the first one that is incomplete; chunks whose CRC does not match
and messages that do not decode as their type are dropped; everything else
is written to a new bag (with CRCs, indexes and metadata).  Nothing is
written over: the source is only read.
"""

from dataclasses import dataclass, field
import glob
import os
from typing import Dict

from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk, StreamReader

from . import contract
from .reader import BagError
from .storage import PARTIAL_SUFFIX, RECOVERING_SUFFIX
from .writer import BagWriter
from ..inputs import kind_of, open_regular


@dataclass
class Recovery:
    """What a recovery kept and lost."""

    source: str
    out: str
    size: int
    read: int = 0
    counts: Dict[str, int] = field(default_factory=dict)
    first_ns: int = None
    last_ns: int = None
    bad_chunks: int = 0
    undecodable: int = 0
    complete: bool = False

    def summary(self) -> str:
        """One paragraph: messages and time span kept, bytes and chunks lost."""
        kept = sum(self.counts.values())
        span = 0.0 if self.first_ns is None else contract.seconds(self.last_ns - self.first_ns)
        text = (f'recovered {kept} messages on {len(self.counts)} topics, {span:.3f} s of '
                f'log time, from {self.source} into {self.out}')
        if self.complete:
            return text + '; the source was complete'
        lost = [f'the last {self.size - self.read} of {self.size} bytes (cut short)'
                if self.read < self.size else 'no bytes (the file only lacked its summary)']
        if self.bad_chunks:
            lost.append(f'{self.bad_chunks} chunks with a wrong CRC')
        if self.undecodable:
            lost.append(f'{self.undecodable} undecodable messages')
        return f'{text}; lost {", ".join(lost)}'


def mcap_file(path: str) -> str:
    """Return the MCAP file of a bag directory (or ``path`` itself if it is one)."""
    if os.path.isfile(path):
        return path
    if not os.path.isdir(path):
        if os.path.exists(path):  # a FIFO or a device, say: reading it would never end
            raise BagError(f'{path} is {kind_of(os.stat(path).st_mode)}, not a bag')
        raise BagError(f'no such bag: {path}')
    files = sorted(glob.glob(os.path.join(glob.escape(path), '*.mcap')))
    if len(files) != 1:
        raise BagError(f'{path} holds {len(files)} .mcap files; name the one to recover')
    return files[0]


def default_destination(path: str) -> str:
    """Return where a recovery of ``path`` goes: the bag's own name, else ``-recovered``."""
    path = path.rstrip(os.sep)
    if path.endswith('.mcap') and os.path.isfile(path):
        path = os.path.dirname(path) or '.'
    if path.endswith(PARTIAL_SUFFIX):
        return path[:-len(PARTIAL_SUFFIX)]
    return path + '-recovered'


def recover(source: str, out: str) -> Recovery:
    """Copy every intact message of ``source`` into a new bag ``out``."""
    path = mcap_file(source)
    result = Recovery(source, out, os.path.getsize(path))
    schemas, channels = {}, {}
    with open_regular(path) as stream, BagWriter(out, partial_suffix=RECOVERING_SUFFIX) as bag:
        reader = StreamReader(stream, emit_chunks=True, record_size_limit=1 << 30)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                result.complete = True
                break
            except Exception:  # a record cut short or garbled: the end of what is usable
                break
            result.read = stream.tell()
            inner = [record]
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception:  # a wrong CRC or a garbled chunk
                    result.bad_chunks += 1
                    continue
            for item in inner:
                if isinstance(item, Schema):
                    schemas[item.id] = item.name
                elif isinstance(item, Channel):
                    channels[item.id] = (item.topic, schemas.get(item.schema_id))
                elif isinstance(item, Message):
                    _copy(bag, channels.get(item.channel_id), item, result)
        if not result.counts:
            raise BagError(f'{source}: no intact message to recover (read {result.read} of '
                           f'{result.size} bytes)')
    return result


def _copy(bag: BagWriter, channel, message: Message, result: Recovery) -> None:
    if channel is None or channel[1] is None:
        result.undecodable += 1
        return
    topic, msgtype = channel
    try:
        contract.TYPESTORE.deserialize_cdr(message.data, msgtype)
    except Exception:  # rosbags raises several types for bytes that are no message
        result.undecodable += 1
        return
    bag.write_raw(topic, msgtype, message.log_time, message.data)
    result.counts[topic] = result.counts.get(topic, 0) + 1
    result.first_ns = message.log_time if result.first_ns is None else min(
        result.first_ns, message.log_time)
    result.last_ns = message.log_time if result.last_ns is None else max(
        result.last_ns, message.log_time)
