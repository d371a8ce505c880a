"""
Topic names, message types and message construction of the bag contract.

Messages are built as rosbags typestore objects (no ROS installation needed)
and serialized to CDR, the same bytes an rclpy publisher puts on the wire.
"""

import math
from typing import Optional, Sequence, Tuple

import numpy as np
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.typesys import get_typestore, Stores

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

JOINT_STATES = '/joint_states'
REFERENCE = '/reference'
CLOCK = '/clock'
RUN_CONFIG = '/run_config'
#: /run_config's ``loop`` of a run whose law was evaluated at every RK4 stage (none: sampled)
CONTINUOUS = 'continuous'
DIAGNOSTICS = '/diagnostics'
#: the plant's URDF, latched (robot_state_publisher's input); not recorded
ROBOT_DESCRIPTION = '/robot_description'
TF = '/tf'
TF_STATIC = '/tf_static'
#: a ROS run's parameter changes, as every node publishes them (rcl_interfaces)
PARAMETER_EVENTS = '/parameter_events'

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
TRAJECTORY_TYPE = 'trajectory_msgs/msg/JointTrajectory'
ARRAY_TYPE = 'std_msgs/msg/Float64MultiArray'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
STRING_TYPE = 'std_msgs/msg/String'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
PARAMETER_EVENT_TYPE = 'rcl_interfaces/msg/ParameterEvent'

_T = TYPESTORE.types


def commands_topic(controller: str) -> str:
    """Topic of a controller's effort commands."""
    return f'/{controller}/commands'


def joint_commands_topic(controller: str) -> str:
    """
    Topic of a controller's stamped effort commands (sensor_msgs/JointState).

    ``header.stamp`` is the stamp of the state the command answers, so the
    plant credits it to that step wherever it arrives; ``name`` lists the
    actuated joints and ``effort`` their efforts (position and velocity
    empty), the command convention of topic-based ros2_control hardware.
    Not a bag topic: bags keep every command on ``commands_topic``.
    """
    return f'/{controller}/joint_commands'


def state_topic(controller: str) -> str:
    """Topic of a controller's internals."""
    return f'/{controller}/state'


def applied_parameters_topic(controller: str) -> str:
    """
    Topic of a controller's parameter changes, each stamped with the state it applies from.

    rcl_interfaces/ParameterEvent, as /parameter_events carries them, but sent when the
    change takes effect (the first state computed with it), so the bag records it there.
    """
    return f'/{controller}/applied_parameters'


def active_controller_topic(plant_node: str) -> str:
    """Latched topic naming the controller in the loop."""
    return f'/{plant_node}/active_controller'


NS_PER_S = 1_000_000_000


def step_ns(step: int, dt: float) -> int:
    """Return the stamp of control step ``step`` [ns]: its simulation time k dt, rounded."""
    return int(round(step * dt * 1e9))


def step_of(t_ns: int, dt: float) -> int:
    """Return the control step whose stamp is nearest ``t_ns``."""
    return int(round(t_ns / (dt * 1e9)))


def seconds(t_ns):
    """Convert nanoseconds, an int or an array, to seconds."""
    return t_ns / 1e9


def split_ns(t_ns: int) -> Tuple[int, int]:
    """Return ``t_ns`` as the (sec, nanosec) of a builtin_interfaces/Time."""
    return int(t_ns // NS_PER_S), int(t_ns % NS_PER_S)


def ns_of(sec, nanosec):
    """Return a (sec, nanosec) pair (ints or integer arrays) in nanoseconds."""
    return sec * NS_PER_S + nanosec


def stamp(t_ns: int):
    """Return a builtin_interfaces/Time for ``t_ns`` nanoseconds."""
    sec, nanosec = split_ns(t_ns)
    return _T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def stamp_ns(stamp) -> int:
    """Return a builtin_interfaces/Time (rclpy's or the typestore's) in nanoseconds."""
    return ns_of(int(stamp.sec), int(stamp.nanosec))


def recorded_effort(applied, n_joints: int) -> list:
    """
    Return the effort a recorded JointState carries: the rule of the bag's effort field.

    A JointState stamped t records the effort applied over the step that
    starts at t, one value per joint (0 on an unactuated joint: the
    cart-pole's pole).  The live message of that step cannot carry it yet
    (the effort is decided after the state is published): it carries the
    previous step's, which is what a recorder realigns.
    """
    padded = [0.0] * n_joints
    padded[:len(applied)] = [float(v) for v in applied]
    return padded


def joint_state(t_ns: int, names: Sequence[str], position, velocity, effort):
    """Build a JointState."""
    header = _T['std_msgs/msg/Header'](stamp=stamp(t_ns), frame_id='')
    return _T[JOINT_STATE_TYPE](header=header, name=list(names),
                                position=np.ascontiguousarray(position, dtype=float),
                                velocity=np.ascontiguousarray(velocity, dtype=float),
                                effort=np.ascontiguousarray(effort, dtype=float))


def joint_command(t_ns: int, names: Sequence[str], effort):
    """Build a stamped command: the efforts of joints ``names`` for the state at ``t_ns``."""
    return joint_state(t_ns, names, (), (), effort)


def trajectory(t_ns: int, names: Sequence[str], position, velocity, acceleration):
    """Build a one-point JointTrajectory (time_from_start zero)."""
    header = _T['std_msgs/msg/Header'](stamp=stamp(t_ns), frame_id='')
    point = _T['trajectory_msgs/msg/JointTrajectoryPoint'](
        positions=np.ascontiguousarray(position, dtype=float),
        velocities=np.ascontiguousarray(velocity, dtype=float),
        accelerations=np.ascontiguousarray(acceleration, dtype=float),
        effort=np.zeros(0), time_from_start=_T['builtin_interfaces/msg/Duration'](
            sec=0, nanosec=0))
    return _T[TRAJECTORY_TYPE](header=header, joint_names=list(names), points=[point])


def float_array(values, labels: Sequence[str] = ()):
    """Build a Float64MultiArray; each label becomes one layout dimension of size 1."""
    dims = [_T['std_msgs/msg/MultiArrayDimension'](label=label, size=1, stride=1)
            for label in labels]
    layout = _T['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0)
    return _T[ARRAY_TYPE](layout=layout, data=np.ascontiguousarray(values, dtype=float))


def transforms(t_ns: int, frames):
    """
    Return a tf2_msgs/TFMessage of ``frames``: (parent, child, xyz, quaternion xyzw) each.

    Every transform carries the stamp ``t_ns``, as robot_state_publisher's do.
    """
    items = []
    for parent, child, xyz, (qx, qy, qz, qw) in frames:
        header = _T['std_msgs/msg/Header'](stamp=stamp(t_ns), frame_id=parent)
        transform = _T['geometry_msgs/msg/Transform'](
            translation=_T['geometry_msgs/msg/Vector3'](x=float(xyz[0]), y=float(xyz[1]),
                                                        z=float(xyz[2])),
            rotation=_T['geometry_msgs/msg/Quaternion'](x=float(qx), y=float(qy), z=float(qz),
                                                        w=float(qw)))
        items.append(_T['geometry_msgs/msg/TransformStamped'](header=header,
                                                              child_frame_id=child,
                                                              transform=transform))
    return _T[TF_TYPE](transforms=items)


def transforms_problem(transforms):
    """Return why a TFMessage's transforms break the contract, or None."""
    if not transforms:
        return 'no transform'
    first = transforms[0].header.stamp
    for item in transforms:
        t = item.transform
        values = (t.translation.x, t.translation.y, t.translation.z, t.rotation.x,
                  t.rotation.y, t.rotation.z, t.rotation.w)
        problem = (stamp_problem(item.header.stamp)
                   or (None if _finite(values) else 'a transform is not finite')
                   or (None if item.header.frame_id and item.child_frame_id
                       else 'a transform names no frame')
                   or (None if stamp_ns(item.header.stamp) == stamp_ns(first)
                       else 'transforms of one message carry different stamps'))
        if problem:
            return problem
    return None


def clock(t_ns: int):
    """Build a Clock."""
    return _T[CLOCK_TYPE](clock=stamp(t_ns))


def string(text: str):
    """Build a String."""
    return _T[STRING_TYPE](data=text)


# The contract's rules on values.  Each takes one message's sequences or, for a
# recording, arrays with one row per message (the bag reader), and returns why the
# values break the rule, or None.  Nodes apply them before they use or record a
# message, the reader before it analyzes a bag.

def _width(values) -> int:
    return values.shape[-1] if isinstance(values, np.ndarray) and values.ndim else len(values)


def _finite(values) -> bool:
    if isinstance(values, np.ndarray):
        return bool(np.isfinite(values).all())
    return all(map(math.isfinite, values))


def names_problem(names: Sequence[str]) -> Optional[str]:
    """Check joint names: at least one, no repeats."""
    if not names:
        return 'no joint names'
    if len(set(names)) != len(names):
        return f'repeated joint names {list(names)[:20]}'
    return None


def joint_values_problem(names: Sequence[str], **fields) -> Optional[str]:
    """Check per-joint fields (``position=...``): a finite value per joint; None: left empty."""
    problem = names_problem(names)
    if problem:
        return problem
    for field, values in fields.items():
        if values is None:  # an optional field left empty
            continue
        if _width(values) != len(names):
            return f'{_width(values)} {field} values for {len(names)} joints'
        if not _finite(values):
            return f'{field} not finite'
    return None


def joint_state_problem(names, position, velocity, effort=()) -> Optional[str]:
    """Check a JointState: positions and velocities of every joint, effort of all or none."""
    return joint_values_problem(names, position=position, velocity=velocity,
                                effort=effort if _width(effort) else None)


def reference_problem(names, positions, velocities, accelerations) -> Optional[str]:
    """Check a /reference point: positions, velocities and accelerations of every joint."""
    return joint_values_problem(names, positions=positions, velocities=velocities,
                                accelerations=accelerations)


def array_problem(values, length: Optional[int] = None,
                  labels: Sequence[str] = ()) -> Optional[str]:
    """
    Check a Float64MultiArray of commands or internals.

    Finite values, ``length`` of them if given, and labels (layout.dim), if
    any, one per value.
    """
    if length is not None and _width(values) != length:
        return f'{_width(values)} values, expected {length}'
    if labels and len(labels) != _width(values):
        return f'{len(labels)} labels for {_width(values)} values'
    if not _finite(values):
        return 'values not finite'
    return None


def stamp_problem(stamp) -> Optional[str]:
    """Check a simulation-time stamp: not before zero, nanoseconds below one second."""
    if stamp.sec < 0 or not 0 <= stamp.nanosec < NS_PER_S:
        return f'stamp {stamp.sec} s {stamp.nanosec} ns is not a simulation time'
    return None


def joint_command_problem(names, effort) -> Optional[str]:
    """Check a stamped command: a finite effort per named joint (position, velocity unused)."""
    return joint_values_problem(names, effort=effort)


def same_joints_problem(names: Sequence[str], expected: Sequence[str]) -> Optional[str]:
    """Check that a message names the joints ``expected`` (in any order)."""
    if sorted(names) != sorted(expected):
        return f'joints {list(names)[:20]} are not {list(expected)}'
    return None


#: the type each contract topic must have, by its last name component
TOPIC_TYPES = {'joint_states': JOINT_STATE_TYPE, 'reference': TRAJECTORY_TYPE,
               'clock': CLOCK_TYPE, 'run_config': STRING_TYPE,
               'active_controller': STRING_TYPE, 'commands': ARRAY_TYPE, 'state': ARRAY_TYPE,
               'loop_stats': ARRAY_TYPE, 'diagnostics': DIAGNOSTICS_TYPE,
               'robot_description': STRING_TYPE, 'tf': TF_TYPE, 'tf_static': TF_TYPE,
               'parameter_events': PARAMETER_EVENT_TYPE}


def latched(topic: str) -> bool:
    """Say whether a topic keeps its last message for late subscribers: transient local."""
    return topic in (RUN_CONFIG, ROBOT_DESCRIPTION, TF_STATIC) \
        or topic.endswith('/active_controller')


#: durations the graph reports for a publisher that sets none (RMW_DURATION_INFINITE)
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


def offered_qos(topic: str) -> Qos:
    """
    Return the QoS a publisher of ``topic`` offers, as rosbag2 records it.

    rosbag2 stores what the graph reports of each publisher, which says
    nothing of history and depth (``unknown``, 0).  The package's publishers are
    reliable, and transient local on the latched topics.
    """
    durability = QosDurability.TRANSIENT_LOCAL if latched(topic) else QosDurability.VOLATILE
    return Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, durability, _INFINITE, _INFINITE,
               QosLiveliness.AUTOMATIC, _INFINITE, False)


def topic_type(topic: str) -> Optional[str]:
    """Return the message type the contract gives ``topic`` (None: not a contract topic)."""
    return TOPIC_TYPES.get(topic.rsplit('/', 1)[-1])


def serialize(message) -> bytes:
    """Serialize a typestore message to CDR bytes."""
    return TYPESTORE.serialize_cdr(message, message.__msgtype__)
