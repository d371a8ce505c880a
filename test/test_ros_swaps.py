"""
Swaps that say what they do, and commands stamped by ros2_control's topic hardware.

A stale ``switch_at``, a swap asked before the first step, an outside controller
swapped out, and the forms of command stamps a realtime plant credits.
"""

import signal
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from ros_helpers import new_domain, seconds_of, set_parameters, switch_when_discovered, Watcher
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from smc_control.bag.reader import read_run
from smc_control.nodes.endpoints import LATCHED_QOS
from std_msgs.msg import String

pytestmark = pytest.mark.ros


def test_a_stale_switch_at_does_not_hold_back_a_plain_swap(procs, tmp_path):
    bag = tmp_path / 'bag'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=1.0', '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        clock = watcher.watch(Clock, '/clock')
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        watcher.spin_until(lambda: clock, sim, what='the run')
        at = round(seconds_of(clock[-1].clock), 3) + 0.3
        assert set_parameters(watcher, sim, '/arm_sim', switch_at=at).successful
        watcher.spin_until(lambda: seconds_of(clock[-1].clock) > at + 0.1, sim,
                           what='switch_at to pass')
        # alone, the controller: at the next step, not refused for a time long gone
        result = set_parameters(watcher, sim, '/arm_sim', controller='rbf_smc')
        assert result.successful, result.reason
        watcher.spin_until(lambda: active and active[-1].data == 'rbf_smc', sim, what='the swap')
        swapped = seconds_of(clock[-1].clock)
        watcher.spin_until(lambda: seconds_of(clock[-1].clock) > swapped + 0.2, sim,
                           what='steps after the swap')
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    assert f'switch_at {at:g} s has passed' in procs.output(sim)
    run = read_run(str(bag))
    assert [name for _, name in run.switches] == ['smc', 'rbf_smc']
    assert run.switches[1][0] > at


def test_a_swap_asked_before_the_first_step_says_so(tmp_path):
    from smc_control.nodes.plant_node import PlantNode
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=new_domain())
    plant = PlantNode('arm', context=context)
    listener = Node('listener', context=context)
    logs = []
    listener.create_subscription(Log, '/rosout', logs.append, QoSProfile(depth=100))
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    try:
        assert plant.set_parameters([Parameter('controller', value='none')])[0].successful
        deadline = time.monotonic() + 30
        while not any('before the first step' in log.msg for log in logs):
            assert time.monotonic() < deadline, [log.msg for log in logs]
            executor.spin_once(timeout_sec=0.05)
            if not any(log.name == 'arm_sim' for log in logs):  # not matched yet: say again
                plant.set_parameters([Parameter('controller', value='none')])
        said = next(log.msg for log in logs if 'before the first step' in log.msg)
        assert said == ('swap to none requested before the first step: none runs from step 0, '
                        'and smc not at all')
        assert [(p.name, p.step) for p in plant.pending][-1] == ('none', 0)
    finally:
        executor.shutdown()
        plant.close()
        plant.destroy_node()
        listener.destroy_node()
        rclpy.shutdown(context=context)


def test_an_outside_controller_swapped_out_is_no_longer_recorded(procs, tmp_path):
    bag = tmp_path / 'bag'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    pd = procs.start('pd_controller', '--ros-args', '-p', 'kp:=[2500.0, 2500.0]',
                     '-p', 'kd:=[100.0, 100.0]')
    with Watcher(procs.domain) as watcher:
        states = watcher.watch(JointState, '/joint_states')
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        watcher.spin_until(lambda: len(states) > 100 and watcher.node.count_publishers(
            '/pd/commands') > 0, sim, what='the run and pd')
        for name in ('pd', 'smc'):
            switch_when_discovered(watcher, name)
            watcher.spin_until(lambda: active and active[-1].data == name, sim, what=name)
            count = len(states)
            watcher.spin_until(lambda: len(states) > count + 300, sim, what='steps')
        assert pd.poll() is None  # pd goes on publishing
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    run = read_run(str(bag))
    assert [name for _, name in run.switches] == ['smc', 'pd', 'smc']
    (_, _), (t_in, _), (t_out, _) = run.switches
    assert t_in <= run.commands['pd'].time.min() and run.commands['pd'].time.max() < t_out
    smc = run.commands['smc'].time
    assert not ((smc >= t_in) & (smc < t_out)).any()


class TopicHardware:
    """
    ros2_control's topic hardware as it writes commands, on a node of its own.

    joint_state_topic_hardware_interface (ros-controls/topic_based_hardware_interfaces,
    ``JointStateTopicSystem::write``): a sensor_msgs/JointState with every joint's name,
    ``header.stamp = get_node()->now()`` and only the effort of each effort interface, on
    its ``joint_commands_topic`` with ``rclcpp::QoS(1)``.  The effort is a PD law on the
    latest state read, as a controller of that controller manager would compute it.
    """

    def __init__(self, domain, use_sim_time):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('hw', context=self.context, parameter_overrides=[
            Parameter('use_sim_time', value=use_sim_time)])
        self.publisher = self.node.create_publisher(JointState, '/hw/joint_commands', 1)
        self.node.create_subscription(JointState, '/joint_states', self.write, 10)
        self.sent = 0
        #: the effort sent -> the stamp [s] of the state it was computed from, and its own
        self.read, self.stamps = {}, {}

    def write(self, state):
        command = JointState(name=list(state.name))
        command.header.stamp = self.node.get_clock().now().to_msg()
        command.effort = [-400.0 * q - 40.0 * v for q, v in zip(state.position, state.velocity)]
        self.publisher.publish(command)
        self.read[tuple(command.effort)] = seconds_of(state.header.stamp)
        self.stamps[tuple(command.effort)] = seconds_of(command.header.stamp)
        self.sent += 1

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.mark.parametrize('use_sim_time', [False, True])
def test_commands_stamped_by_ros2_control_topic_hardware_are_taken_in_realtime(
        procs, tmp_path, use_sim_time):
    bag = tmp_path / 'bag'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'mode:=realtime', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=1.0', '-p', f'bag:={bag}')
    hardware = TopicHardware(procs.domain, use_sim_time)
    with Watcher(procs.domain) as watcher:
        watcher.executor.add_node(hardware.node)  # one executor: the watcher's spins serve it
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        watcher.spin_until(lambda: hardware.sent > 50, sim, what='the hardware writing')
        switch_when_discovered(watcher, 'hw')
        watcher.spin_until(lambda: active and active[-1].data == 'hw', sim, what='the swap')
        sent = hardware.sent
        watcher.spin_until(lambda: hardware.sent > sent + 800, sim, what='commands')
        watcher.executor.remove_node(hardware.node)
    hardware.close()
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    log = procs.output(sim)
    assert '/hw/joint_commands' not in log.split('rejected messages:')[-1], log[-2000:]
    run = read_run(str(bag))
    t_swap = run.switches[-1][0]
    after = run.time >= t_swap
    stats = run.loop_stats.sample_at(run.time[after])
    fresh = stats[:, run.loop_stats.labels.index('fresh')]
    assert fresh.sum() > 0  # today's main rejected every one of them
    # credited to the latest state published at or before its stamp: with the wall clock
    # never one before the state it was computed from; with sim time the stamp is the last
    # tick the hardware had (the plant ticks before the state), so exactly that step
    commands = run.commands['hw']
    rows = commands.values.tolist()
    read = np.array([hardware.read[tuple(row)] for row in rows])
    lag = np.round((commands.time - read) * 1000).astype(int)
    print(f'fresh {fresh.mean():.3f} of {fresh.size} steps; credited to the state read: '
          f'{np.mean(lag == 0):.3f} of {lag.size}, later: {np.mean(lag > 0):.3f}')
    if use_sim_time:
        stamps = np.array([hardware.stamps[tuple(row)] for row in rows])
        np.testing.assert_allclose(commands.time, stamps, rtol=0, atol=1e-9)
    else:
        assert lag.min() >= 0
    # every effort applied once one of its commands is held is one of them (the latest held,
    # in realtime), and each command is recorded at the step it was credited to
    sent = {tuple(row) for row in commands.values.tolist()}
    held = run.loop_stats.sample_at(run.time)[:, run.loop_stats.labels.index('watchdog')] > 0
    # before the first, nothing was held: zero effort
    first = next(t for t, row in zip(run.time, run.effort.tolist()) if tuple(row) in sent)
    taken = (run.time >= first) & ~held  # and not zeroed by the watchdog
    applied = run.effort[taken]
    stray = [(t, row) for t, row in zip(run.time[taken], applied.tolist())
             if tuple(row) not in sent]
    assert applied.shape[0] > 500 and not stray, (t_swap, commands.time.min(), stray[:5])
    assert np.isin(commands.time, run.time).all()
    # the PD holds the arm near zero (gravity, uncompensated, leaves an offset)
    assert np.abs(run.position[-100:]).max() < 0.2
