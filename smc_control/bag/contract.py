"""
Topic names, message types and message construction of the bag contract.

Messages are built as rosbags typestore objects (no ROS installation needed)
and serialized to CDR, the same bytes an rclpy publisher puts on the wire.
"""

from typing import Sequence

import numpy as np
from rosbags.typesys import get_typestore, Stores

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

JOINT_STATES = '/joint_states'
REFERENCE = '/reference'
CLOCK = '/clock'
RUN_CONFIG = '/run_config'

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
TRAJECTORY_TYPE = 'trajectory_msgs/msg/JointTrajectory'
ARRAY_TYPE = 'std_msgs/msg/Float64MultiArray'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
STRING_TYPE = 'std_msgs/msg/String'

_T = TYPESTORE.types


def commands_topic(controller: str) -> str:
    """Topic of a controller's effort commands."""
    return f'/{controller}/commands'


def state_topic(controller: str) -> str:
    """Topic of a controller's internals."""
    return f'/{controller}/state'


def active_controller_topic(plant_node: str) -> str:
    """Latched topic naming the controller in the loop."""
    return f'/{plant_node}/active_controller'


def stamp(t_ns: int):
    """Return a builtin_interfaces/Time for ``t_ns`` nanoseconds."""
    return _T['builtin_interfaces/msg/Time'](sec=int(t_ns // 1_000_000_000),
                                             nanosec=int(t_ns % 1_000_000_000))


def joint_state(t_ns: int, names: Sequence[str], position, velocity, effort):
    """Build a JointState."""
    header = _T['std_msgs/msg/Header'](stamp=stamp(t_ns), frame_id='')
    return _T[JOINT_STATE_TYPE](header=header, name=list(names),
                                position=np.ascontiguousarray(position, dtype=float),
                                velocity=np.ascontiguousarray(velocity, dtype=float),
                                effort=np.ascontiguousarray(effort, dtype=float))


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


def clock(t_ns: int):
    """Build a Clock."""
    return _T[CLOCK_TYPE](clock=stamp(t_ns))


def string(text: str):
    """Build a String."""
    return _T[STRING_TYPE](data=text)


def serialize(message) -> bytes:
    """Serialize a typestore message to CDR bytes."""
    return TYPESTORE.serialize_cdr(message, message.__msgtype__)
