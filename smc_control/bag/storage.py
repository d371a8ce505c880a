"""
The MCAP file of a bag, written with the ``mcap`` library so that every chunk carries a CRC.

rosbags' own MCAP storage writes chunk CRCs of 0 ("not computed"), so one
flipped bit in a recorded value goes unnoticed by every reader.  This storage
keeps rosbags' writer for what it does well (connections, message
definitions, type hashes, metadata.yaml) and hands the file to ``mcap``'s
writer, which computes a CRC-32 of every chunk and of the data section;
rosbags' reader checks the chunk CRCs on every read.  The records are the
ones rosbag2's MCAP plugin writes: profile ``ros2``, ``ros2msg`` schemas,
CDR channels with ``offered_qos_profiles`` and ``topic_type_hash`` metadata,
and a ``rosbag2`` metadata record holding the serialized metadata.
"""

from itertools import chain
from pathlib import Path
import struct

from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer as McapFileWriter
from rosbags.rosbag2 import StoragePlugin, Writer

#: a bag's temporary directory name: the bag's name plus this, until it is closed
PARTIAL_SUFFIX = '.partial'
#: uncompressed bytes per chunk (as rosbag2's default MCAP storage preset)
CHUNK_SIZE = 1024 * 1024
#: the distribution bags are written for (metadata.yaml's ros_distro), and rosbags' own entry
ROS_DISTRO = 'jazzy'
ROSBAGS_DISTRO = 'rosbags'


#: the temporary suffix of a bag that ``smc_control recover`` is writing
RECOVERING_SUFFIX = '.recovering'
TEMPORARY_SUFFIXES = (PARTIAL_SUFFIX, RECOVERING_SUFFIX)


def final_name(directory: Path) -> str:
    """Return the bag's name: its directory's, without a temporary suffix."""
    name = directory.name
    for suffix in TEMPORARY_SUFFIXES:
        if name.endswith(suffix):
            return name[:-len(suffix)]
    return name


#: an MCAP Message record's opcode, length, channel id, sequence, log time and publish time
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_OPCODE, _MESSAGE_FIELDS = 0x05, 22
#: a MessageIndex record's opcode, length, channel id and the length of its entries
_INDEX = struct.Struct('<BQHI')
_INDEX_OPCODE = 0x07


class LeanMessageIndex(MessageIndex):
    """``mcap``'s MessageIndex record, its entries packed at once (two calls an entry there)."""

    def write(self, stream) -> None:
        """Write the record as ``MessageIndex.write`` does, byte for byte."""
        size = 16 * len(self.records)
        stream.write(_INDEX.pack(_INDEX_OPCODE, 6 + size, self.channel_id, size))
        stream.write(struct.pack(f'<{2 * len(self.records)}Q', *chain.from_iterable(self.records)))


class LeanMcapWriter(McapFileWriter):
    """
    ``mcap``'s writer, with its ``add_message`` in fewer Python steps and the same bytes.

    The library's builds a record object and writes each field through its
    own call, which made a recorded message cost several times what the
    recorder spends on it otherwise.  This one updates the same statistics,
    chunk and message index (the writer's own, mcap 1.6.0) and writes the
    record in one piece, and each chunk's message index records likewise
    (``LeanMessageIndex``); a test compares its files with the library's, byte
    for byte.
    """

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0):
        """Add one message to the chunk in progress, as ``mcap.writer.Writer`` does."""
        statistics, chunk = self._Writer__statistics, self._Writer__chunk_builder
        if statistics.message_count == 0 or log_time < statistics.message_start_time:
            statistics.message_start_time = log_time
        if log_time > statistics.message_end_time:
            statistics.message_end_time = log_time
        statistics.channel_message_counts[channel_id] += 1
        statistics.message_count += 1
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = LeanMessageIndex(channel_id=channel_id,
                                                                         records=[])
        buffer = chunk.record_writer._buffer
        index.records.append((log_time, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(_MESSAGE.pack(_MESSAGE_OPCODE, _MESSAGE_FIELDS + len(data), channel_id,
                                   sequence, log_time, publish_time))
        buffer.write(data)
        if buffer.tell() > self._Writer__chunk_size:
            self._Writer__finalize_chunk()


class CrcMcapStorage:
    """A rosbags storage plugin writing ``<bag>.mcap`` through ``mcap``'s writer."""

    def __init__(self, path: Path, compression) -> None:
        """Create ``<bag name>.mcap`` in the bag directory ``path`` (compression: none)."""
        self.path = path / f'{final_name(path)}.mcap'
        self.stream = self.path.open('xb')
        self.writer = LeanMcapWriter(self.stream, chunk_size=CHUNK_SIZE,
                                     compression=CompressionType.NONE,
                                     enable_crcs=True, enable_data_crcs=True)
        self.writer.start(profile='ros2', library='smc_control (mcap writer)')
        self.schemas = {}
        self.channels = {}

    def add_msgtype(self, connection) -> None:
        """Register the schema (message definition) of a new message type."""
        encoding = 'ros2msg' if connection.msgdef.format.name == 'MSG' else 'ros2idl'
        self.schemas[connection.msgtype] = self.writer.register_schema(
            connection.msgtype, encoding, connection.msgdef.data.encode())

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        """Register a topic's channel with the metadata rosbag2 writes."""
        self.channels[connection.id] = self.writer.register_channel(
            connection.topic, connection.ext.serialization_format,
            self.schemas[connection.msgtype],
            {'offered_qos_profiles': offered_qos_profiles,
             'topic_type_hash': connection.digest})

    def write(self, connection, timestamp: int, data) -> None:
        """Add one message (log time = publish time = ``timestamp``; ``data``: bytes-like)."""
        self.writer.add_message(self.channels[connection.id], timestamp, data, timestamp)

    def flush(self) -> None:
        """Write the chunk in progress to the file now (what a killed recorder keeps)."""
        self.writer.flush()

    def close(self, version: int, metadata: str) -> None:
        """Write the metadata record, the summary and the footer; close the file."""
        self.writer.add_metadata('rosbag2', {'serialized_metadata': as_jazzy(metadata)})
        self.writer.finish()
        self.stream.close()

    def abort(self) -> None:
        """Close the file without a summary."""
        self.stream.close()


def as_jazzy(metadata: str) -> str:
    """Return rosbags' metadata text with the ROS distribution the bag is for."""
    return metadata.replace(f'ros_distro: {ROSBAGS_DISTRO}', f'ros_distro: {ROS_DISTRO}', 1)


class CrcWriter(Writer):
    """rosbags' rosbag2 writer with :class:`CrcMcapStorage` as its MCAP storage."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: CrcMcapStorage}

    def write(self, connection, timestamp: int, data) -> None:
        """
        Write one message as rosbags does, without looking the connection up among all.

        rosbags checks that the connection is one of the bag's by comparing it
        with each, field by field, on every message; ours come from
        ``add_connection`` of this writer.  No per-message compression here.
        """
        self.storage.write(connection, timestamp, data)
        self.counts[connection.id] += 1
        if timestamp < self.min_timestamp:
            self.min_timestamp = timestamp
        if timestamp > self.max_timestamp:
            self.max_timestamp = timestamp

    def close(self) -> None:
        """Close as rosbags does, then name the bag's ROS distribution in metadata.yaml."""
        super().close()
        text = self.metapath.read_text(encoding='utf-8')
        temporary = self.metapath.with_suffix('.yaml.tmp')
        temporary.write_text(as_jazzy(text), encoding='utf-8')
        temporary.replace(self.metapath)
