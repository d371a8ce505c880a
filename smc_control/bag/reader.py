"""
Read any rosbag2 bag carrying the contract topics into numpy arrays.

Bags from ``smc_control simulate``, from the ROS nodes' recorder and from
``ros2 bag record`` (with other topics beside) read the same way.  Every
failure (no such path, not a bag, a truncated or corrupted file, missing
topics) raises :class:`BagError` with a one-line reason.
"""

from dataclasses import dataclass, field
import gc
import os
from typing import Dict, List, Optional, Tuple

import numpy as np

from . import cdr, contract
from ..inputs import check_regular, NotARegularFile


def _known_joints() -> Dict[Tuple[str, ...], str]:
    """Return {joint names: system} of the fixed systems, to name a bag without /run_config."""
    from ..systems import SYSTEMS
    return {system.joint_names: name for name, system in SYSTEMS.items()
            if system.specialize_for is None}


class BagError(Exception):
    """A bag cannot be read or lacks what the analysis needs."""


@dataclass
class Series:
    """A topic's numbers: times [s] (log time) and values (N, k)."""

    time: np.ndarray
    values: np.ndarray
    labels: Tuple[str, ...] = ()

    def column(self, label: str) -> np.ndarray:
        """Return the column called ``label``."""
        return self.values[:, self.labels.index(label)]

    def sample_at(self, times: np.ndarray) -> np.ndarray:
        """Return the latest value at or before each of ``times`` (NaN before the first)."""
        index = np.searchsorted(self.time, times, side='right') - 1
        out = np.full((len(times), self.values.shape[1]), np.nan)
        valid = index >= 0
        out[valid] = self.values[index[valid]]
        return out


@dataclass
class RunData:
    """One recorded run, joint columns in ``joint_names`` order, rows at the state stamps."""

    path: str
    system: Optional[str]
    joint_names: Tuple[str, ...]
    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    ref_position: np.ndarray
    ref_velocity: np.ndarray
    ref_acceleration: np.ndarray
    commands: Dict[str, Series] = field(default_factory=dict)
    states: Dict[str, Series] = field(default_factory=dict)
    switches: List[Tuple[float, str]] = field(default_factory=list)
    run_config: Optional[dict] = None
    loop_stats: Optional[Series] = None
    #: the ``systems.System`` the run was recorded from, resolved for its plant (None: unknown)
    descriptor: Optional[object] = None
    #: (time [s], node, parameter, new value or None when deleted) of each change in a ROS
    #: run, at the step the plant received it (``/parameter_events``)
    parameter_changes: List[Tuple[float, str, str, object]] = field(default_factory=list)

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = desired - actual per joint."""
        return self.ref_position - self.position


def _open_reader(path: str):
    from rosbags.rosbag2 import Reader
    if not os.path.exists(path):
        raise BagError(f'no such bag: {path}')
    if os.path.isdir(path) and not os.path.exists(os.path.join(path, 'metadata.yaml')):
        raise BagError(f'{path} is not a rosbag2 bag (no metadata.yaml)')
    files = [path] if not os.path.isdir(path) else [
        os.path.join(path, name) for name in os.listdir(path) if name.endswith(('.yaml', '.mcap'))]
    for name in files:  # a FIFO or a device would block the reader, or never end
        try:
            check_regular(name)
        except NotARegularFile as error:
            raise BagError(f'not a bag: {error}') from None
        except OSError:
            continue  # a dangling link, say: the reader says what it misses
    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:  # rosbags raises several types for broken files
        raise BagError(f'cannot open bag {path}: {_reason(error)}') from None
    return reader


def _reason(error: Exception) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def _fallback(msgtype: str):
    """Return a one-message decoder with the same output as the fast path."""
    def decode_one(data: bytes):
        message = contract.TYPESTORE.deserialize_cdr(data, msgtype)
        values, strings, stamp_ns = {}, {}, 0
        if msgtype == contract.JOINT_STATE_TYPE:
            stamp_ns = contract.stamp_ns(message.header.stamp)
            values = {'position': message.position, 'velocity': message.velocity,
                      'effort': message.effort}
            strings = {'name': list(message.name)}
        elif msgtype == contract.TRAJECTORY_TYPE:
            stamp_ns = contract.stamp_ns(message.header.stamp)
            strings = {'joint_names': list(message.joint_names)}
            if message.points:
                point = message.points[0]
                values = {'points.0.positions': point.positions,
                          'points.0.velocities': point.velocities,
                          'points.0.accelerations': point.accelerations}
        elif msgtype == contract.ARRAY_TYPE:
            values = {'data': message.data}
            strings = {f'dim.{i}.label': [d.label] for i, d in enumerate(message.layout.dim)}
        return stamp_ns, values, strings
    return decode_one


def _decode(raw, msgtype):
    try:
        return cdr.decode(raw, msgtype, _fallback(msgtype))
    except Exception as error:
        raise BagError(f'cannot decode {msgtype} messages: {_reason(error)}') from None


def read_run(path: str, t_from: Optional[float] = None, t_to: Optional[float] = None,
             require_reference: bool = True) -> RunData:
    """
    Read the contract topics of the bag at ``path``; optionally keep only [t_from, t_to].

    Without ``require_reference`` a bag lacking /reference reads with NaN references.
    """
    reader = _open_reader(path)
    try:
        raw = _collect(reader)
    finally:
        reader.close()
    return _assemble(path, raw, t_from, t_to, require_reference)


def run_of(result, path: str = '') -> RunData:
    """
    Return the run a bag written from offline ``result`` reads as, without the bag.

    The same numbers :func:`read_run` gives for ``bag.writer.write_result``'s
    bag (a test compares them): stamps of the contract, the recorded effort
    rule, the controller's commands and internals, the run configuration as
    /run_config carries it.  So a run is analyzed the same from a simulation
    as from its bag.
    """
    from .. import safe_yaml
    from .writer import run_config_text
    config, labels = result.config, tuple(result.labels)
    system = config.system
    n = len(system.joint_names)
    time = contract.seconds(np.array([contract.step_ns(k, config.dt)
                                      for k in range(len(result.time))], dtype=np.int64))
    effort = np.array([contract.recorded_effort(row, n) for row in result.effort.tolist()],
                      dtype=float).reshape(len(time), n)
    controller = config.controller
    return RunData(path, system.name, tuple(system.joint_names), time,
                   result.state[:, :n].copy(), result.state[:, n:].copy(), effort,
                   result.ref_position, result.ref_velocity, result.ref_acceleration,
                   commands={controller: Series(time, result.command)},
                   states={controller: Series(time, result.internals, labels)},
                   switches=[(0.0, controller)],
                   run_config=safe_yaml.load(run_config_text(config, result.continuous),
                                             contract.RUN_CONFIG),
                   descriptor=system)


def _collect(reader) -> Dict[str, tuple]:
    """Return {topic: (msgtype, [log time ns], [raw bytes])} for the topics used."""
    wanted = {}
    for connection in reader.connections:
        topic, msgtype = connection.topic, connection.msgtype
        if (topic in (contract.JOINT_STATES, contract.REFERENCE, contract.RUN_CONFIG,
                      contract.PARAMETER_EVENTS)
                or topic.endswith(('/commands', '/state', '/active_controller',
                                   '/loop_stats'))):
            wanted.setdefault(topic, (msgtype, [], []))
            if wanted[topic][0] != msgtype:
                raise BagError(f'topic {topic} is recorded with two types')
            expected = contract.topic_type(topic)
            if expected and msgtype != expected:
                raise BagError(f'{topic} has type {msgtype}, expected {expected}')
    connections = [c for c in reader.connections if c.topic in wanted]
    if not connections:
        return wanted
    # Millions of small bytes objects and no cycles among them: the cyclic garbage
    # collector would rescan the growing lists again and again (it doubled the time).
    collecting = gc.isenabled()
    gc.disable()
    try:
        for connection, timestamp, data in reader.messages(connections=connections):
            entry = wanted[connection.topic]
            entry[1].append(timestamp)
            entry[2].append(data)
    except Exception as error:
        raise BagError(f'cannot read messages of {reader.path}: {_reason(error)}') from None
    finally:
        if collecting:
            gc.enable()
    return wanted


def _assemble(path, raw, t_from, t_to, require_reference) -> RunData:
    if contract.JOINT_STATES not in raw or not raw[contract.JOINT_STATES][2]:
        raise BagError(f'bag {path} has no {contract.JOINT_STATES} messages')
    msgtype, _, messages = raw[contract.JOINT_STATES]
    stamps, columns, strings = _decode(messages, msgtype)
    bag_names = tuple(strings.get('name', ()))
    empty = np.zeros((len(messages), 0))
    problem = contract.joint_state_problem(
        bag_names, columns.get('position', empty), columns.get('velocity', empty),
        columns.get('effort', empty))
    if problem:
        raise BagError(f'bag {path}: {contract.JOINT_STATES} breaks the contract: {problem} '
                       f'(in {len(messages)} messages; a wrong length reads as not finite)')
    run_config, descriptor = _run_config(path, raw)
    system = run_config.get('system') if run_config else None
    if system is None:
        system = next((name for names, name in _known_joints().items()
                       if sorted(names) == sorted(bag_names)), None)
        if system is not None:
            from ..systems import SYSTEMS
            descriptor = SYSTEMS[system]
    canonical = _canonical_order(system, bag_names)
    order = [bag_names.index(name) for name in canonical]
    time = contract.seconds(stamps)
    keep = np.ones(len(time), dtype=bool)
    if t_from is not None:
        keep &= time >= t_from
    if t_to is not None:
        keep &= time <= t_to
    if not keep.any():
        raise BagError(f'bag {path} has no {contract.JOINT_STATES} messages in the time window')
    time = time[keep]

    def joints(name):
        values = columns.get(name)
        if values is None or values.shape[1] != len(bag_names):  # a JointState without effort
            return np.full((len(time), len(canonical)), np.nan)
        return values[keep][:, order]

    position, velocity, effort = joints('position'), joints('velocity'), joints('effort')
    ref = _reference(raw, canonical, time)
    if ref is None:
        if require_reference:
            raise BagError(f'bag {path} has no {contract.REFERENCE} messages')
        ref = tuple(np.full_like(position, np.nan) for _ in range(3))
    commands, states, switches, loop_stats = {}, {}, [], None
    for topic, (msgtype, times, messages) in raw.items():
        if not messages:
            continue
        if topic.endswith('/active_controller'):
            for t_ns, data in zip(times, messages):
                try:
                    text = contract.TYPESTORE.deserialize_cdr(data, msgtype).data
                except Exception as error:
                    raise BagError(f'{topic} of bag {path} does not decode: '
                                   f'{_reason(error)}') from None
                switches.append((contract.seconds(t_ns), text))
        elif msgtype == contract.ARRAY_TYPE and topic.endswith(('/commands', '/state',
                                                                '/loop_stats')):
            _, cols, strs = _decode(messages, msgtype)
            labels = tuple(strs[f'dim.{i}.label'][0] for i in range(len(strs))
                           if f'dim.{i}.label' in strs)
            series = Series(contract.seconds(np.asarray(times)),
                            cols.get('data', np.zeros((len(times), 0))), labels)
            name = topic.strip('/').rsplit('/', 1)[0]
            if topic.endswith('/commands'):
                commands[name] = series
            elif topic.endswith('/state'):
                states[name] = series
            else:
                loop_stats = series
    switches.sort(key=lambda switch: switch[0])  # stable: swaps of one step in their order
    changes = _parameter_changes(path, raw.get(contract.PARAMETER_EVENTS))
    return RunData(path, system, canonical, time, position, velocity, effort, *ref,
                   commands=commands, states=states, switches=switches,
                   run_config=run_config, loop_stats=loop_stats, descriptor=descriptor,
                   parameter_changes=changes)


#: rcl_interfaces/msg/ParameterType's values, and the ParameterValue field each fills
_VALUE_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                 5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                 8: 'double_array_value', 9: 'string_array_value'}


def _parameter_changes(path, recorded) -> list:
    """Return (time, node, name, value) of each recorded parameter change, in time order."""
    if not recorded or not recorded[2]:
        return []
    msgtype, times, messages = recorded
    changes = []
    for t_ns, data in zip(times, messages):
        try:
            event = contract.TYPESTORE.deserialize_cdr(data, msgtype)
        except Exception as error:
            raise BagError(f'{contract.PARAMETER_EVENTS} of bag {path} does not decode: '
                           f'{_reason(error)}') from None
        for parameter in event.changed_parameters:
            field_name = _VALUE_FIELDS.get(parameter.value.type)
            value = getattr(parameter.value, field_name) if field_name else None
            if isinstance(value, np.ndarray):
                value = value.tolist()
            changes.append((contract.seconds(t_ns), event.node, parameter.name, value))
        changes += [(contract.seconds(t_ns), event.node, parameter.name, None)
                    for parameter in event.deleted_parameters]
    return changes


def _canonical_order(system, bag_names) -> Tuple[str, ...]:
    for names, name in _known_joints().items():
        if name == system and sorted(names) == sorted(bag_names):
            return names
    return tuple(bag_names)


def _run_config(path, raw) -> tuple:
    """
    Return the bag's /run_config document and the system it resolves to ((None, None) without).

    The document is checked against the declared parameters.
    """
    if contract.RUN_CONFIG not in raw or not raw[contract.RUN_CONFIG][2]:
        return None, None
    from .. import config, safe_yaml
    from ..systems import SYSTEMS
    msgtype, _, messages = raw[contract.RUN_CONFIG]
    try:
        text = contract.TYPESTORE.deserialize_cdr(messages[-1], msgtype).data
        document = safe_yaml.load(text, f'{contract.RUN_CONFIG} of bag {path}')
    except safe_yaml.YamlError as error:
        raise BagError(str(error)) from None
    except Exception as error:
        raise BagError(f'{contract.RUN_CONFIG} of bag {path} does not decode: '
                       f'{_reason(error)}') from None
    system = document.get('system') if isinstance(document, dict) else None
    if not isinstance(system, str) or system not in SYSTEMS:
        raise BagError(f'{contract.RUN_CONFIG} of bag {path} names no known system '
                       f'({safe_yaml.shown(system)}; known: {", ".join(SYSTEMS)})')
    loop = document.get('loop')
    if loop is not None and loop != contract.CONTINUOUS:
        raise BagError(f'{contract.RUN_CONFIG} of bag {path} names loop '
                       f'{safe_yaml.shown(loop)}: only {contract.CONTINUOUS} (or none) is known')
    params = document.get('params', {})
    try:
        resolved = config.build(system, documents=[params], outside=True)
    except config.ConfigError as error:
        raise BagError(f'{contract.RUN_CONFIG} of bag {path} is not a valid configuration: '
                       f'{error}') from None
    return document, resolved.system


_REFERENCE_FIELDS = ('points.0.positions', 'points.0.velocities', 'points.0.accelerations')


def _reference(raw, names, time):
    if contract.REFERENCE not in raw or not raw[contract.REFERENCE][2]:
        return None
    msgtype, _, messages = raw[contract.REFERENCE]
    stamps, columns, strings = _decode(messages, msgtype)
    ref_names = list(strings.get('joint_names', ()))
    if sorted(ref_names) != sorted(names):
        raise BagError(f'{contract.REFERENCE} joints {ref_names} do not match '
                       f'{contract.JOINT_STATES} joints {list(names)}')
    empty = np.zeros((len(messages), 0))
    problem = contract.reference_problem(
        ref_names, *(columns.get(key, empty) for key in _REFERENCE_FIELDS))
    if problem:
        raise BagError(f'{contract.REFERENCE} breaks the contract: {problem} (in '
                       f'{len(messages)} messages; a wrong length reads as not finite)')
    order = [ref_names.index(n) for n in names]
    sort = np.argsort(stamps, kind='stable')
    ref_time = contract.seconds(stamps[sort])
    out = []
    for key in _REFERENCE_FIELDS:
        series = Series(ref_time, columns[key][sort][:, order])
        out.append(series.sample_at(time))
    return tuple(out)
