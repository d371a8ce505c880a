"""
Benchmark (not a test): bag analysis speed against iterating the raw messages.

Makes a bag with N = 1,000,000 /joint_states messages plus matching /reference
and /smc/commands messages (a 1 kHz arm run of 1000 s: the stamps and numbers
patched into pre-serialized messages), then prints, in one run:

* the time to merely iterate the raw messages with rosbags;
* the time of ``smc_control analyze`` without plots (read + vectorized decode
  + every metric), and its ratio to raw iteration (goal: within 2x);
* the time of a naive loop deserializing every message with rosbags, and its
  ratio to the analysis.
"""

import os
import shutil
import sys
import tempfile
import time

import numpy as np
from rosbags.rosbag2 import Reader

from smc_control.analysis.report import analyze
from smc_control.bag import contract
from smc_control.bag.reader import read_run
from smc_control.bag.writer import BagWriter

N = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
RATE = 1000.0


def patched(template: bytes, n: int, stamp_offset, double_offsets, columns, stamps_ns):
    """Return n copies of ``template`` with stamps and doubles replaced, as a uint8 matrix."""
    matrix = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
    if stamp_offset is not None:
        sec = (stamps_ns // 1_000_000_000).astype('<i4')
        nsec = (stamps_ns % 1_000_000_000).astype('<u4')
        matrix[:, stamp_offset:stamp_offset + 4] = sec.view(np.uint8).reshape(n, 4)
        matrix[:, stamp_offset + 4:stamp_offset + 8] = nsec.view(np.uint8).reshape(n, 4)
    for offset, values in zip(double_offsets, columns):
        width = values.shape[1] * 8
        matrix[:, offset:offset + width] = np.ascontiguousarray(
            values, dtype='<f8').view(np.uint8).reshape(n, width)
    return matrix


def make_bag(path):
    from smc_control.bag.cdr import LAYOUTS, walk
    t = np.arange(N) / RATE
    stamps = np.round(t * 1e9).astype(np.int64)
    names = ('joint1', 'joint2')
    qd = np.column_stack((np.sin(np.pi * t), np.cos(np.pi * t)))
    dqd = np.pi * np.column_stack((np.cos(np.pi * t), -np.sin(np.pi * t)))
    ddqd = -np.pi ** 2 * qd
    q = qd + 0.01 * np.exp(-t)[:, None]
    dq = dqd - 0.01 * np.exp(-t)[:, None]
    u = np.column_stack((30 * np.sin(np.pi * t), 10 * np.cos(np.pi * t))) + \
        0.1 * np.sign(np.sin(2 * np.pi * 200 * t))[:, None]
    topics = {
        contract.JOINT_STATES: (contract.joint_state(0, names, [0, 0], [0, 0], [0, 0]),
                                ('position', 'velocity', 'effort'), (q, dq, u)),
        contract.REFERENCE: (contract.trajectory(0, names, [0, 0], [0, 0], [0, 0]),
                             ('points.0.positions', 'points.0.velocities',
                              'points.0.accelerations'), (qd, dqd, ddqd)),
        '/smc/commands': (contract.float_array([0, 0]), ('data',), (u,)),
    }
    matrices = {}
    for topic, (message, fields, columns) in topics.items():
        data = contract.serialize(message)
        layout = walk(data, LAYOUTS[message.__msgtype__])
        stamp = 4 + layout.stamps['stamp'] if 'stamp' in layout.stamps else None
        offsets = [4 + layout.doubles[f][0] for f in fields]
        matrices[topic] = (message.__msgtype__,
                           patched(data, N, stamp, offsets, columns, stamps))
    with BagWriter(path) as bag:
        bag.write(contract.RUN_CONFIG, 0, contract.string('system: arm\n'))
        bag.write('/arm_sim/active_controller', 0, contract.string('smc'))
        for k in range(N):
            for topic, (msgtype, matrix) in matrices.items():
                bag.write_raw(topic, msgtype, int(stamps[k]), matrix[k].tobytes())
            if k % 100000 == 0:
                print(f'  writing: {k / N:.0%}', file=sys.stderr, flush=True)


def iterate_raw(path):
    count = 0
    with Reader(path) as reader:
        for _ in reader.messages():
            count += 1
    return count


def naive(path):
    rows = {}
    with Reader(path) as reader:
        for connection, timestamp, data in reader.messages():
            msg = contract.TYPESTORE.deserialize_cdr(data, connection.msgtype)
            if connection.msgtype == contract.JOINT_STATE_TYPE:
                rows.setdefault('q', []).append(msg.position)
                rows.setdefault('dq', []).append(msg.velocity)
                rows.setdefault('u', []).append(msg.effort)
            elif connection.msgtype == contract.TRAJECTORY_TYPE:
                rows.setdefault('qd', []).append(msg.points[0].positions)
            elif connection.msgtype == contract.ARRAY_TYPE:
                rows.setdefault('cmd', []).append(msg.data)
    return {k: np.array(v) for k, v in rows.items()}


def timed(label, func, *args):
    start = time.perf_counter()
    value = func(*args)
    elapsed = time.perf_counter() - start
    print(f'{label}: {elapsed:.2f} s')
    return value, elapsed


def main():
    directory = tempfile.mkdtemp(prefix='smc_bench_')
    path = os.path.join(directory, 'bag')
    try:
        print(f'making a bag with {N:,} /joint_states, /reference and /smc/commands messages')
        timed('write', make_bag, path)
        count, raw = timed('iterate raw messages with rosbags', iterate_raw, path)
        report, full = timed('analyze (no plots)', lambda: analyze(read_run(path)))
        assert report['segments'][0]['joints']['joint1']['tracking']['rmse'] > 0
        _, slow = timed('naive per-message deserialize loop', naive, path)
        print(f'{count:,} messages')
        print(f'analyze / raw iteration: {full / raw:.2f}x (goal <= 2x)')
        print(f'naive deserialize / analyze: {slow / full:.1f}x')
    finally:
        shutil.rmtree(directory)


if __name__ == '__main__':
    main()
