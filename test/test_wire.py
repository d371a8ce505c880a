"""The loop's fixed-layout message codec against rclpy's own serialization."""

import math

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from smc_control.bag import contract, fixed
from smc_control.nodes import wire
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

NAMES = ['joint1', 'joint2']


def test_encoded_messages_are_what_rclpy_reads():
    states = fixed.joint_states(NAMES)
    data = states.encode(3_000_000_007, (0.1, -0.2), (math.pi, 4.0), (5.0, -6.0))
    msg = deserialize_message(data, JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 7)
    assert list(msg.name) == NAMES
    assert list(msg.position) == [0.1, -0.2] and list(msg.velocity) == [math.pi, 4.0]
    assert list(msg.effort) == [5.0, -6.0]
    assert states.decode(data) == (3_000_000_007, [(0.1, -0.2), (math.pi, 4.0), (5.0, -6.0)])

    reference = fixed.reference(['pole'])
    msg = deserialize_message(reference.encode(10, (1.0,), (2.0,), (3.0,)), JointTrajectory)
    point = msg.points[0]
    assert msg.header.stamp.nanosec == 10 and list(msg.joint_names) == ['pole']
    assert (list(point.positions), list(point.velocities), list(point.accelerations)) == \
        ([1.0], [2.0], [3.0])

    internals = fixed.float_array(2, ('s1', 's2'))
    msg = deserialize_message(internals.encode(None, (7.0, 8.0)), Float64MultiArray)
    assert [d.label for d in msg.layout.dim] == ['s1', 's2'] and list(msg.data) == [7.0, 8.0]


def test_other_layouts_are_left_to_the_full_deserializer():
    states = fixed.joint_states(NAMES)
    swapped = contract.serialize(contract.joint_state(0, NAMES[::-1], [1, 2], [3, 4], [5, 6]))
    assert states.decode(bytes(swapped)) is None  # same size, other names
    longer = contract.serialize(contract.joint_state(0, NAMES + ['joint3'], [1, 2, 3],
                                                     [3, 4, 5], [5, 6, 7]))
    assert states.decode(bytes(longer)) is None
    assert states.decode(states.encode(0, (1, 2), (3, 4), (5, 6))[:-8]) is None  # truncated
    command = fixed.float_array(2)
    three = bytes(contract.serialize(contract.float_array([1.0, 2.0, 3.0])))
    assert command.decode(three) is None
    # rclpy's serializer leaves the 4 padding bytes before the doubles as they were in
    # memory: with anything but zeros there the fast path declines, and the full
    # deserializer reads the message right
    ours = command.encode(None, (1.5, -2.5))
    assert command.decode(ours) == (None, [(1.5, -2.5)])
    junk = bytearray(ours)
    junk[16:20] = b'ds_:'
    assert command.decode(bytes(junk)) is None
    assert list(wire.deserialize(bytes(junk), Float64MultiArray).data) == [1.5, -2.5]
    rclpy_bytes = serialize_message(Float64MultiArray(data=[1.5, -2.5]))
    expected = (None, [(1.5, -2.5)]) if rclpy_bytes[16:20] == bytes(4) else None
    assert command.decode(rclpy_bytes) == expected
    assert list(wire.deserialize(rclpy_bytes, Float64MultiArray).data) == [1.5, -2.5]
    assert wire.deserialize(b'\x00\x01\x00\x00\x05\x00\x00\x00', Float64MultiArray) is None
