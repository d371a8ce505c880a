"""Vectorized CDR decoding against rosbags' own deserializer."""

import numpy as np
from smc_control.bag import contract
from smc_control.bag.cdr import decode
from smc_control.bag.reader import _fallback


def serialized(messages):
    return [contract.serialize(m) for m in messages]


def test_fast_path_equals_rosbags_and_mixed_layouts_fall_back():
    rng = np.random.default_rng(5)
    messages = []
    for k in range(50):
        names = ('joint1', 'joint2') if k % 7 else ('joint2', 'joint1')  # reordered rows
        values = rng.normal(size=(3, 2))
        if k % 7 == 0:
            values = values[:, ::-1]  # the same physical values, listed in the other order
        messages.append(contract.joint_state(k * 1000, names, *values))
    frame = contract.joint_state(3, ('joint1', 'joint2'), [1, 2], [3, 4], [5, 6])
    frame.header.frame_id = 'a longer frame id'  # another size: a second fast-path layout
    messages.append(frame)
    calls = []

    def counting(data):
        calls.append(1)
        return _fallback(contract.JOINT_STATE_TYPE)(data)
    stamps, columns, strings = decode(serialized(messages), contract.JOINT_STATE_TYPE,
                                      counting)
    assert strings['name'] == ['joint2', 'joint1']  # the first message sets the order
    for k, message in enumerate(messages):
        order = [list(message.name).index(n) for n in strings['name']]
        assert stamps[k] == message.header.stamp.sec * 10 ** 9 + message.header.stamp.nanosec
        assert np.array_equal(columns['position'][k], message.position[order])
        assert np.array_equal(columns['effort'][k], message.effort[order])
    # rows whose skeleton (names) differs from the first one of their size took the fallback
    assert len(calls) == sum(1 for k in range(50) if k % 7)


def test_float_arrays_and_trajectories():
    arrays = [contract.float_array([k, -k, 0.5 * k], ('a', 'b', 'c')) for k in range(10)]
    _, columns, strings = decode(serialized(arrays), contract.ARRAY_TYPE,
                                 _fallback(contract.ARRAY_TYPE))
    assert np.array_equal(columns['data'][:, 1], -np.arange(10))
    assert [strings[f'dim.{i}.label'][0] for i in range(3)] == ['a', 'b', 'c']
    points = [contract.trajectory(k, ('pole',), [0.1 * k], [k], [-k]) for k in range(5)]
    stamps, columns, _ = decode(serialized(points), contract.TRAJECTORY_TYPE,
                                _fallback(contract.TRAJECTORY_TYPE))
    assert np.array_equal(stamps, np.arange(5))
    assert np.allclose(columns['points.0.positions'][:, 0], 0.1 * np.arange(5))
    assert np.array_equal(columns['points.0.accelerations'][:, 0], -np.arange(5))
