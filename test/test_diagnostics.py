"""The plant's loop on /diagnostics, as ros2_control's controller manager reports its own."""

import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from ros_helpers import seconds_of, Watcher
from rosbags.rosbag2 import Reader
from smc_control.bag import contract

pytestmark = pytest.mark.ros


OK, WARN = 0, 1


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


def level_of(status):
    return status.level if isinstance(status.level, int) else ord(status.level)


def test_lockstep_run_records_its_diagnostics(procs, tmp_path):
    bag = tmp_path / 'diag'
    # paced at twice real time, 2 s of wall time: as fast as it goes, a quiet host ran the
    # 4 s in under the wall second between two reports
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=4.0',
                      '-p', 'real_time_factor:=2.0', '-p', f'bag:={bag}')
    started = time.monotonic()
    assert procs.wait(sim, timeout=300) == 0, procs.output(sim)
    wall = time.monotonic() - started
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        assert [c.msgtype for c in connections] == [contract.DIAGNOSTICS_TYPE]
        reports = [contract.TYPESTORE.deserialize_cdr(data, c.msgtype)
                   for c, _, data in reader.messages(connections=connections)]
    assert 1 <= len(reports) <= wall + 1  # once a wall second
    steps = []
    for report in reports:
        (status,) = report.status
        values = values_of(status)
        assert status.name == 'arm_sim: control loop' and level_of(status) == OK
        assert values['fresh commands [%]'] == '100.00' and values['mode'] == 'lockstep'
        assert values['late (total)'] == values['missing (total)'] == '0'
        assert values['active controller'] == 'smc'
        for key in ('achieved rate [steps/s]', 'latency p50 [ms]', 'latency p99 [ms]',
                    'watchdog trips (window)', 'publishers on the command topic'):
            assert key in values
        steps.append(int(values['steps']))
        # stamped with the step it reports at, so the bag places it in sim time
        assert report.header.stamp.sec * 10**9 + report.header.stamp.nanosec == pytest.approx(
            (int(values['steps']) - 1) * 1e6, abs=1)
    assert steps == sorted(steps) and 0 < steps[-1] <= 4000


def test_realtime_diagnostics_arrive_at_one_hertz_and_warn(procs):
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0', '-p', 'mode:=realtime',
                      '-p', 'plant_only:=true')  # no controller: every command is missing
    with Watcher(procs.domain) as watcher:
        reports = watcher.watch(DiagnosticArray, '/diagnostics')
        watcher.spin_until(lambda: len(reports) >= 4, sim, what='four reports')
    # realtime at 1 kHz: a report every wall second is one every 1000 steps or so, as the
    # plant's own stamps and step counts say
    stamps = [seconds_of(r.header.stamp) for r in reports[:4]]
    steps = [int(values_of(r.status[0])['steps']) for r in reports[:4]]
    for a, b, m, n in zip(stamps, stamps[1:], steps, steps[1:]):
        assert 0.5 < b - a < 1.5 and 500 < n - m < 1500
    (status,) = reports[-1].status
    values = values_of(status)
    assert level_of(status) == WARN and values['mode'] == 'realtime'
    assert int(values['missing (window)']) > 500 and values['fresh commands [%]'] == '0.00'
