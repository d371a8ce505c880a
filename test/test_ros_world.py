"""
The loop among the tools ROS users reach for.

Built interface packages, live /tf, namespaces, swaps that say what they do, and
commands stamped by ros2_control's topic hardware.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from ros_helpers import new_domain, Processes, ROOT, seconds_of, Watcher
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from smc_control.bag.reader import read_run
from smc_control.nodes.endpoints import LATCHED_QOS
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.ros

#: tf2_msgs/msg/TFMessage's type hash in ROS 2 Jazzy
TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


@pytest.fixture
def procs(tmp_path):
    processes = Processes(tmp_path, new_domain())
    yield processes
    processes.stop_all()


def type_hash(package, kind, name):
    path = os.path.join(sys.prefix, 'share', package, kind, f'{name}.json')
    with open(path) as stream:
        return json.load(stream)['type_hashes'][0]['hash_string']


def test_the_interface_packages_are_built_with_jazzy_s_definitions():
    from controller_manager_msgs.srv import ListControllers, SwitchController
    from rosbags.typesys import get_typestore, Stores
    from rosbags.typesys.msg import get_types_from_msg
    assert type_hash('tf2_msgs', 'msg', 'TFMessage') == TF_HASH
    # the generated hashes are those of the vendored definitions (rosbags hashes them itself)
    store = get_typestore(Stores.ROS2_JAZZY)
    folder = os.path.join(ROOT, 'interfaces', 'controller_manager_msgs', 'msg')
    for name in ('ChainConnection', 'ControllerState'):
        with open(os.path.join(folder, f'{name}.msg')) as stream:
            store.register(get_types_from_msg(stream.read(),
                                              f'controller_manager_msgs/msg/{name}'))
        assert store.hash_rihs01(f'controller_manager_msgs/msg/{name}') == \
            type_hash('controller_manager_msgs', 'msg', name)
    assert SwitchController.Request.STRICT == 2 and ListControllers.Response().controller == []
    # a second install finds them built from the same files, and builds nothing
    again = subprocess.run([sys.executable, os.path.join(ROOT, 'interfaces', 'build.py')],
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert again.stdout.count('is installed (built here)') == 2, again.stdout


def test_live_tf_gives_each_state_s_link_frames(procs):
    from smc_control.models.link_frames import LinkFrames
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0')
    with Watcher(procs.domain) as watcher:
        transforms = watcher.watch(TFMessage, '/tf')
        states = watcher.watch(JointState, '/joint_states')
        description = watcher.watch(String, '/robot_description', LATCHED_QOS)
        watcher.spin_until(lambda: len(transforms) > 300 and description, sim,
                           what='/tf and /robot_description')
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    frames = LinkFrames(description[-1].data, ['joint1', 'joint2'])
    by_stamp = {seconds_of(s.header.stamp): s for s in states}
    compared = 0
    for message in transforms:
        stamps = {seconds_of(t.header.stamp) for t in message.transforms}
        assert len(stamps) == 1
        state = by_stamp.get(stamps.pop())
        if state is None:
            continue
        expected = frames.transforms(list(state.position))
        got = [[t.transform.translation.x, t.transform.translation.y,
                t.transform.translation.z, t.transform.rotation.x, t.transform.rotation.y,
                t.transform.rotation.z, t.transform.rotation.w] for t in message.transforms]
        assert [(t.header.frame_id, t.child_frame_id) for t in message.transforms] == \
            frames.pairs
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        compared += 1
    assert compared > 200


def test_two_namespaced_loops_share_a_domain_each_deterministic(procs, tmp_path):
    runs = {}
    for namespace in ('r1', 'r2'):
        runs[namespace] = procs.start('arm_sim', '--ros-args', '-r', f'__ns:=/{namespace}',
                                      '-p', 'duration:=0.0', '-p', 'real_time_factor:=0.0',
                                      '-p', f'bag:={tmp_path / namespace}')
    wanted = {f'/{ns}/{topic}' for ns in runs
              for topic in ('joint_states', 'clock', 'smc/joint_commands', 'reference')}
    with Watcher(procs.domain) as watcher:
        seen = {ns: watcher.watch(JointState, f'/{ns}/joint_states') for ns in runs}

        def topics():
            return {name for name, _ in watcher.node.get_topic_names_and_types()}
        for proc in runs.values():
            watcher.spin_until(lambda: wanted <= topics() and all(
                len(states) > 1000 for states in seen.values()), proc, what='both loops')
        assert not {'/joint_states', '/clock', '/reference'} & topics()  # none at the root
    for proc in runs.values():
        proc.send_signal(signal.SIGINT)
    for proc in runs.values():
        assert procs.wait(proc) == 0, procs.output(proc)
    first, second = (read_run(str(tmp_path / ns)) for ns in runs)
    n = min(len(first.time), len(second.time))
    assert n > 1000
    for field in ('time', 'position', 'velocity', 'effort'):
        assert np.array_equal(getattr(first, field)[:n], getattr(second, field)[:n]), field
    commands = min(first.commands['smc'].values.shape[0], second.commands['smc'].values.shape[0])
    assert np.array_equal(first.commands['smc'].values[:commands],
                          second.commands['smc'].values[:commands])


def set_parameters(watcher, proc, node, **values):
    client = watcher.node.create_client(SetParameters, f'{node}/set_parameters')
    watcher.spin_until(client.service_is_ready, proc, what='the parameter service')
    future = client.call_async(SetParameters.Request(parameters=[
        Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]))
    watcher.spin_until(future.done, proc, what='the answer')
    return future.result().results[0]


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
    from smc_control.nodes.switch import set_controller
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
            deadline = time.monotonic() + 60
            while True:  # the plant discovers pd on its own time
                ok, why = set_controller(watcher.node, '/arm_sim', name,
                                         executor=watcher.executor)
                if ok or time.monotonic() > deadline:
                    break
            assert ok, why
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
        #: the effort sent -> the stamp [s] of the state it was computed from
        self.read = {}

    def write(self, state):
        command = JointState(name=list(state.name))
        command.header.stamp = self.node.get_clock().now().to_msg()
        command.effort = [-400.0 * q - 40.0 * v for q, v in zip(state.position, state.velocity)]
        self.publisher.publish(command)
        self.read[tuple(command.effort)] = seconds_of(state.header.stamp)
        self.sent += 1

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.mark.parametrize('use_sim_time', [False, True])
def test_commands_stamped_by_ros2_control_topic_hardware_are_taken_in_realtime(
        procs, tmp_path, use_sim_time):
    from smc_control.nodes.switch import set_controller
    bag = tmp_path / 'bag'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'mode:=realtime', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=1.0', '-p', f'bag:={bag}')
    hardware = TopicHardware(procs.domain, use_sim_time)
    with Watcher(procs.domain) as watcher:
        watcher.executor.add_node(hardware.node)  # one executor: the watcher's spins serve it
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        watcher.spin_until(lambda: hardware.sent > 50, sim, what='the hardware writing')
        deadline = time.monotonic() + 60
        while True:
            ok, why = set_controller(watcher.node, '/arm_sim', 'hw', executor=watcher.executor)
            if ok or time.monotonic() > deadline:
                break
        assert ok, why
        watcher.spin_until(lambda: active and active[-1].data == 'hw', sim, what='the swap')
        sent = hardware.sent
        watcher.spin_until(lambda: hardware.sent > sent + 1500, sim, what='commands')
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
    # credited to the latest state published when it was stamped: never one before the state
    # it was computed from (with sim time, the stamp is the last tick the hardware had: the
    # plant ticks before the state, so it has that state's tick, or the one before)
    commands = run.commands['hw']
    read = np.array([hardware.read[tuple(row)] for row in commands.values.tolist()])
    lag = np.round((commands.time - read) * 1000).astype(int)
    print(f'fresh {fresh.mean():.3f} of {fresh.size} steps; credited to the state read: '
          f'{np.mean(lag == 0):.3f} of {lag.size}, later: {np.mean(lag > 0):.3f}')
    assert lag.min() >= (-1 if use_sim_time else 0)
    # every effort applied after the hardware's first command is one of its commands (the
    # latest held, in realtime), and each command is recorded at the step it was credited to
    sent = {tuple(row) for row in commands.values.tolist()}
    applied = run.effort[run.time >= commands.time.min()]
    assert applied.shape[0] > 1000 and all(tuple(row) in sent for row in applied.tolist())
    assert np.isin(commands.time, run.time).all()
    # the PD holds the arm near zero (gravity, uncompensated, leaves an offset)
    assert np.abs(run.position[-100:]).max() < 0.2


def test_a_ros_bag_holds_every_node_s_parameters_and_can_be_repeated_from(procs, tmp_path):
    bag, again = tmp_path / 'ros', tmp_path / 'again'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0', '-p', 'smc:k:=[7.0, 6.0]',
                      '-p', 'reference:reference.amplitude:=[0.8, 0.8]', '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        states = watcher.watch(JointState, '/joint_states')
        watcher.spin_until(lambda: len(states) > 300, sim, what='the run')
        assert set_parameters(watcher, sim, '/smc', **{'lambda': [12.0, 12.0]}).successful
        count = len(states)
        watcher.spin_until(lambda: len(states) > count + 300, sim, what='steps after')
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    run = read_run(str(bag))
    params = run.run_config['params']
    assert params['smc']['ros__parameters']['k'] == [7.0, 6.0]  # the controller's own
    assert params['rbf_smc']['ros__parameters']  # every controller of the loop
    assert params['/**']['ros__parameters']['reference']['amplitude'] == [0.8, 0.8]
    [(t_change, node, name, value)] = run.parameter_changes
    assert (node, name, value) == ('/smc', 'lambda', [12.0, 12.0]) and 0.3 <= t_change
    text = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'smc_control'),
                           'analyze', str(bag)], capture_output=True, text=True, timeout=120)
    assert text.returncode == 0, text.stderr
    assert f"parameter change at t = {t_change:.3f} s: '/smc' 'lambda' = [12.0, 12.0]" in \
        text.stdout
    # the bag alone repeats the run, up to its first run-time change: the same numbers, to
    # the rounding of the reference (the reference node samples it with numpy, the offline
    # loop compiled), as test_lockstep_ros_run_equals_offline_simulation has it
    repeated = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'smc_control'),
                               'simulate', '--from-bag', str(bag), '--bag', str(again),
                               '--quiet'], capture_output=True, text=True, timeout=120)
    assert repeated.returncode == 0, repeated.stderr
    assert f'changes its controller or parameters at t = {t_change:g} s' in repeated.stderr
    offline = read_run(str(again))
    n = len(offline.time)
    assert n == round(t_change * 1000)
    for field, tolerance in (('position', 1e-9), ('velocity', 1e-9), ('effort', 1e-6)):
        assert np.abs(getattr(run, field)[:n] - getattr(offline, field)).max() < tolerance


def test_the_multi_process_layout_in_a_namespace_records_its_own_loop(procs, tmp_path):
    """
    Every node of the layout under one namespace, as a launch file's PushRosNamespace puts it.

    ros2/launch_ros (jazzy) ``actions/push_ros_namespace.py`` sets the ``ros_namespace``
    launch configuration, and ``actions/node.py`` prefixes each node's namespace with it
    and passes ``-r __ns:=<namespace>`` among the node's ROS arguments.  A second loop in
    the root namespace runs beside it on the same domain and stays out of its bag.
    """
    from smc_control import config
    from smc_control.loop import single
    bag = tmp_path / 'multi'
    ns = ['-r', '__ns:=/r1']
    recorder = procs.start('recorder', '--ros-args', *ns, '-p', f'bag:={bag}')
    procs.start('reference', '--ros-args', *ns, '-p', 'system:=arm')
    procs.start('controller', '--ros-args', *ns, '-p', 'system:=arm', '-p', 'type:=smc')
    plant = procs.start('arm_sim', '--ros-args', *ns, '-p', 'plant_only:=true',
                        '-p', 'duration:=1.0', '-p', 'real_time_factor:=0.0',
                        '-p', 'wait_for_recorder:=true')
    other = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                        '-p', 'real_time_factor:=0.0', '-p', 'controller:=computed_torque')
    assert procs.wait(plant, timeout=180) == 0, procs.output(plant)
    recorder.send_signal(signal.SIGINT)
    assert procs.wait(recorder, timeout=60) == 0, procs.output(recorder)
    assert other.poll() is None
    run = read_run(str(bag))
    assert len(run.time) == 1000 and set(run.commands) == {'smc'}
    offline = single.simulate(config.build('arm', 'smc'), duration=1.0)
    assert np.abs(run.position - offline.position()).max() < 1e-9
    # the last state is recorded with the effort it reports (the recorder has no next one)
    assert np.abs(run.effort[:-1] - offline.effort[:-1]).max() < 1e-6
