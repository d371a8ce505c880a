"""
Write rosbag2 MCAP bags (metadata version 9, CDR, chunk CRCs) with rosbags and mcap.

A bag is written into ``<bag>.partial`` and renamed to ``<bag>`` when it is
closed, so a bag directory under its own name is always complete.  A write
that fails (a full disk) removes the partial bag and raises
:class:`BagWriteError`; a process killed while recording leaves the partial
bag, which ``smc_control recover`` turns into a readable one.
"""

import time
from typing import Callable, Optional

from rosbags.rosbag2 import StoragePlugin
import yaml

from . import contract, fixed
from .storage import CrcWriter, PARTIAL_SUFFIX
from ..config import clock_interval
from ..loop.results import SimulationResult
from ..outputs import OutputError, Pending, WriteFailed


class BagWriteError(WriteFailed):
    """Writing a bag failed (a full disk, say); the partial bag was removed."""


class BagWriter:
    """A rosbag2 writer whose topics are registered on first use."""

    def __init__(self, path: str, flush_interval: Optional[float] = None,
                 partial_suffix: str = PARTIAL_SUFFIX):
        """
        Open a new bag at ``path``, written as ``path + partial_suffix``; refuse an existing one.

        A live recording gives ``flush_interval`` (wall seconds): the chunk in
        progress is written out at least that often, so a killed process loses
        no more than that (see ``smc_control recover``).
        """
        self.path = str(path)
        self.flush_interval = flush_interval
        self._flushed_at = time.monotonic()
        self._pending = Pending(self.path, 'directory', None, partial_suffix, create=False)
        self._writer = CrcWriter(self._pending.path, version=9,
                                 storage_plugin=StoragePlugin.MCAP)
        self._connections = {}
        self._offered = {}
        self.counts = {}
        try:
            self._writer.open()
        except OSError as error:  # e.g. a read-only or special file system: before any work
            self.abort()
            raise OutputError(f'cannot write bag {self.path}: {error.strerror or error}') \
                from None

    @property
    def partial_path(self) -> str:
        """Where the bag is written until it is closed."""
        return self._pending.path

    def _guard(self, action, *args):
        """Run a write; on an OSError remove the partial bag and raise BagWriteError."""
        try:
            return action(*args)
        except OSError as error:
            self._failed(error)

    def _failed(self, error: OSError):
        """Remove the partial bag after a failed write and raise BagWriteError."""
        self.abort()
        raise BagWriteError(f'writing bag {self.path} failed: {error.strerror or error}; the '
                            'partial bag was removed') from None

    def offer(self, topic: str, profiles) -> None:
        """Record ``topic`` with these offered QoS profiles (its publishers') from now on."""
        self._offered[topic] = list(profiles)

    def connection(self, topic: str, msgtype: str):
        """Return the connection of ``topic``, adding it on first use."""
        if topic not in self._connections:
            offered = self._offered.get(topic) or [contract.offered_qos(topic)]
            self._connections[topic] = self._guard(
                lambda: self._writer.add_connection(topic, msgtype, typestore=contract.TYPESTORE,
                                                    offered_qos_profiles=offered))
            self.counts[topic] = 0
        return self._connections[topic]

    def write_raw(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        """Write already serialized CDR bytes."""
        writer = self._writer
        if writer is None:
            raise BagWriteError(f'bag {self.path} is closed')
        connection = self._connections.get(topic) or self.connection(topic, msgtype)
        try:  # ``_guard`` written out: a call less on every message of a live recording
            writer.write(connection, int(t_ns), data)
            if self.flush_interval is not None:
                now = time.monotonic()
                if now - self._flushed_at >= self.flush_interval:
                    self._flushed_at = now
                    writer.storage.flush()
        except OSError as error:
            self._failed(error)
        self.counts[topic] += 1

    def write(self, topic: str, t_ns: int, message) -> None:
        """Serialize and write a typestore message."""
        self.write_raw(topic, message.__msgtype__, t_ns, contract.serialize(message))

    def close(self) -> bool:
        """
        Finish the MCAP file, write metadata.yaml and move the bag into place (idempotent).

        Return whether the bag is in place (False after :meth:`abort`).
        """
        if self._writer is not None:
            self._guard(self._writer.close)
            self._writer = None
            try:
                self._pending.commit()
            except (OSError, OutputError) as error:
                raise BagWriteError(f'bag {self.path} could not be moved into place '
                                    f'({error}); it is complete in {self.partial_path}') \
                    from None
        return self._pending.committed

    def abort(self) -> None:
        """Drop the bag: close the file and remove the partial directory (idempotent)."""
        writer, self._writer = self._writer, None
        if writer is not None and writer.storage is not None:
            try:
                writer.abort()
            except OSError:
                pass
        self._pending.abort()

    def __enter__(self):
        """Use as a context manager."""
        return self

    def __exit__(self, exc_type, *exc):
        """Close on success; on an error drop the partial bag."""
        if exc_type is None:
            self.close()
        else:
            self.abort()


def run_config_text(result_config, continuous: bool = False, nodes=None) -> str:
    """
    Return the YAML recorded on /run_config: system name plus the params file.

    A continuous run (the law at every RK4 stage) adds ``loop: continuous``
    (``contract.CONTINUOUS``); a sampled run's text has no such key.  ``nodes``:
    sections of other nodes of a ROS run ({node name: its parameters, nested}).
    """
    document = {'system': result_config.system.name,
                'params': result_config.as_params_file()}
    for name, values in (nodes or {}).items():
        document['params'].setdefault(name, {'ros__parameters': values})
    if continuous:
        document['loop'] = contract.CONTINUOUS
    return yaml.safe_dump(document, sort_keys=False)


def write_result(result: SimulationResult, bag,
                 progress: Optional[Callable[[float], None]] = None) -> dict:
    """
    Write an offline run to a new bag and close it; return the message count per topic.

    ``bag`` is a path or a :class:`BagWriter` opened before the run (which checks
    the destination before any work is done).
    """
    config = result.config
    # a run that swapped controllers records each stretch as the plant node does: the
    # active controller's answers, none for ``none``, the swap at the step it lands on
    segments = result.segments or ((0, config.controller, result.labels, result.internals),)
    records = [StepRecord(config, labels, name, answers=not result.segments or name != 'none')
               for _, name, labels, _ in segments]
    starts = {start: (index, name) for index, (start, name, _, _) in enumerate(segments)}
    record = records[0]
    # rows as lists of floats: packing floats costs less than packing numpy scalars
    rows = zip(result.state.tolist(), result.effort.tolist(), result.ref_position.tolist(),
               result.ref_velocity.tolist(), result.ref_acceleration.tolist(),
               result.command.tolist(),
               (row for _, _, _, internals in segments for row in internals.tolist()))
    with (bag if isinstance(bag, BagWriter) else BagWriter(bag)) as bag:
        bag.write(contract.RUN_CONFIG, 0,
                  contract.string(run_config_text(config, result.continuous)))
        if record.description is not None:  # as the plant node gives them
            bag.write(contract.ROBOT_DESCRIPTION, 0, contract.string(record.description))
            for topic, msgtype, data in record.static():
                bag.write_raw(topic, msgtype, 0, data)
        steps = len(result.time)
        report_every = max(1, steps // 100)
        for k, row in enumerate(rows):
            t_ns = contract.step_ns(k, config.dt)
            if k in starts:
                index, name = starts[k]
                record = records[index]
                bag.write(contract.active_controller_topic(config.system.node_name), t_ns,
                          contract.string(name))
            for topic, msgtype, data in record.messages(k, t_ns, *row):
                bag.write_raw(topic, msgtype, t_ns, data)
            if progress and (k + 1) % report_every == 0:
                progress((k + 1) / steps)
        return dict(bag.counts)


class StepRecord:
    """The messages that record one step of an offline run, as the plant node records them."""

    def __init__(self, config, labels, controller: Optional[str] = None, answers=True):
        """
        Lay out this run's messages once (``bag.fixed``): joint names and sizes are fixed.

        ``controller``: whose commands and internals (default the run's);
        ``answers``: false records neither (``none`` in a ROS run answers nothing).
        """
        controller = controller or config.controller
        self.answers = answers
        names = config.system.joint_names
        self.n_joints = len(names)
        self.clock_every = clock_interval(config.run)  # as the plant node ticks it
        self.clock = (contract.CLOCK, contract.CLOCK_TYPE, fixed.clock())
        self.states = (contract.JOINT_STATES, contract.JOINT_STATE_TYPE, fixed.joint_states(names))
        self.reference = (contract.REFERENCE, contract.TRAJECTORY_TYPE, fixed.reference(names))
        self.command = (contract.commands_topic(controller), contract.ARRAY_TYPE,
                        fixed.float_array(config.system.n_inputs))
        self.internals = (contract.state_topic(controller), contract.ARRAY_TYPE,
                          fixed.float_array(len(labels), labels))
        #: the robot's URDF and link frames (/robot_description, /tf), when it has them
        self.description, _ = config.system.description(config.plant)
        self.frames = self.tf = None
        if self.description is not None:
            from ..models.link_frames import LinkFrames  # Pinocchio: only for a bag
            self.frames = LinkFrames(self.description, names)
            self.tf = fixed.TransformsMessage(self.frames.pairs)

    def static(self):
        """Return the (topic, type, CDR bytes) of the fixed joints' transforms (/tf_static)."""
        if self.frames is None or not self.frames.static_pairs:
            return []
        data = fixed.TransformsMessage(self.frames.static_pairs).encode(0, self.frames.static())
        return [(contract.TF_STATIC, contract.TF_TYPE, data)]

    def messages(self, k, t_ns, state, effort, position, velocity, acceleration, command,
                 internals):
        """Return the (topic, type, CDR bytes) that record step ``k`` at ``t_ns``."""
        n = self.n_joints
        out = []
        if k % self.clock_every == 0:
            topic, msgtype, layout = self.clock
            out.append((topic, msgtype, layout.encode(t_ns)))
        topic, msgtype, layout = self.states
        out.append((topic, msgtype, layout.encode(t_ns, state[:n], state[n:],
                                                  contract.recorded_effort(effort, n))))
        if self.tf is not None:
            out.append((contract.TF, contract.TF_TYPE,
                        self.tf.encode(t_ns, self.frames.transforms(state[:n]))))
        topic, msgtype, layout = self.reference
        out.append((topic, msgtype, layout.encode(t_ns, position, velocity, acceleration)))
        if self.answers:
            for (topic, msgtype, layout), values in ((self.command, command),
                                                     (self.internals, internals)):
                out.append((topic, msgtype, layout.encode(None, values)))
        return out

    def bytes_per_step(self) -> float:
        """Return the bag bytes one step takes, on average over clock ticks."""
        layouts = [layout for _, _, layout in (self.states, self.reference, self.command,
                                               self.internals)] + [self.tf] * (self.tf is not None)
        sizes = [len(layout.template) + MESSAGE_OVERHEAD for layout in layouts]
        return sum(sizes) + (len(self.clock[2].template) + MESSAGE_OVERHEAD) / self.clock_every


#: bytes an MCAP file spends on one message besides its data (record and index entry)
MESSAGE_OVERHEAD = 31 + 16
