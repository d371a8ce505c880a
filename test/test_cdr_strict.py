"""What the nodes take from the wire, the bag's readers read: cdr.problem as strict as they are."""

from mcap_ros2._dynamic import generate_dynamic
import pytest
from rclpy.serialization import serialize_message
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from smc_control.bag import cdr, fixed
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

STORE = get_typestore(Stores.ROS2_JAZZY)


def decoders(msgtype):
    text, _ = STORE.generate_msgdef(msgtype, ros_version=2)  # as rosbag2 records it
    mcap = generate_dynamic(msgtype, text)[msgtype]
    return [lambda data: STORE.deserialize_cdr(data, msgtype), mcap]


def point():
    return JointTrajectoryPoint(positions=[0.1, 0.2], velocities=[0.3, 0.4],
                                accelerations=[0.5, 0.6])


def labelled():
    msg = Float64MultiArray(data=[1.0, 2.0])
    msg.layout.dim = [MultiArrayDimension(label='s1', size=1, stride=1),
                      MultiArrayDimension(label='s2', size=1, stride=1)]
    return msg


#: valid messages of every contract type: rclpy's (Fast DDS leaves bytes after some) and ours
VALID = [
    ('std_msgs/msg/Float64MultiArray', serialize_message(labelled())),
    ('std_msgs/msg/Float64MultiArray', serialize_message(Float64MultiArray())),
    ('std_msgs/msg/Float64MultiArray', fixed.float_array(2, ('s1', 's2')).encode(None, [1., 2.])),
    ('sensor_msgs/msg/JointState', serialize_message(JointState(
        name=['joint1', 'joint2'], position=[0.1, 0.2], velocity=[0.3, 0.4], effort=[]))),
    ('sensor_msgs/msg/JointState', fixed.joint_states(['joint1', 'joint2']).encode(
        5_000_000, [0.1, 0.2], [0.3, 0.4], [1.0, 2.0])),
    ('trajectory_msgs/msg/JointTrajectory', serialize_message(JointTrajectory(
        joint_names=['joint1', 'joint2'], points=[point()]))),
    ('trajectory_msgs/msg/JointTrajectory', fixed.reference(['joint1', 'joint2']).encode(
        5_000_000, [0.1, 0.2], [0.3, 0.4], [0.5, 0.6])),
    ('rosgraph_msgs/msg/Clock', serialize_message(Clock())),
]


@pytest.mark.parametrize('msgtype, data', VALID, ids=lambda v: v if isinstance(v, str) else '')
def test_every_valid_message_passes_and_is_recorded_as_decoders_read_it(msgtype, data):
    assert cdr.problem(data, msgtype) is None
    for decode in decoders(msgtype):
        decode(cdr.exact(data, msgtype))
        decode(cdr.exact(bytes(data) + bytes(range(1, 13)), msgtype))  # bytes after it


@pytest.mark.parametrize('msgtype, data', VALID, ids=lambda v: v if isinstance(v, str) else '')
def test_no_single_byte_corruption_passes_that_a_decoder_refuses(msgtype, data):
    # every field in turn: each byte of the message set to each of these values
    read = decoders(msgtype)
    caught = passed = 0
    for offset in range(len(data)):
        for value in (0x00, 0x01, 0x7f, 0x80, 0xff):
            if data[offset] == value:
                continue
            mutated = bytearray(data)
            mutated[offset] = value
            if cdr.problem(bytes(mutated), msgtype) is not None:
                caught += 1
                continue
            passed += 1
            recorded = cdr.exact(bytes(mutated), msgtype)
            for decode in read:
                decode(recorded)  # raises if our check let through what a reader refuses
    assert passed > 0  # the numbers themselves may be anything: they are checked elsewhere
    if msgtype != 'rosgraph_msgs/msg/Clock':
        assert caught > 0


@pytest.mark.parametrize('corruption', ['no NUL', 'invalid UTF-8', 'length past the end'])
def test_the_strings_rclpy_takes_and_decoders_refuse_are_refused(corruption):
    from rclpy.serialization import deserialize_message
    data = bytearray(serialize_message(labelled()))
    at = data.index(b's1\x00')
    if corruption == 'no NUL':
        data[at + 2] = ord('x')
    elif corruption == 'invalid UTF-8':
        data[at] = 0xff
    else:
        data[at - 4] = 200
    if corruption != 'length past the end':
        deserialize_message(bytes(data), Float64MultiArray)  # rclpy takes these
    assert cdr.problem(bytes(data), 'std_msgs/msg/Float64MultiArray') is not None
