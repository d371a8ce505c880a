"""
The loop among the tools ROS users reach for.

Built interface packages, live /tf, namespaces (one loop each, and the multi-process
layout), and bags that hold every node's parameters and repeat their run.
"""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from ros_helpers import ROOT, seconds_of, set_parameters, Watcher
from sensor_msgs.msg import JointState
from smc_control.bag.reader import read_run
from smc_control.nodes.endpoints import LATCHED_QOS
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.ros

#: tf2_msgs/msg/TFMessage's type hash in ROS 2 Jazzy
TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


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
                len(states) > 500 for states in seen.values()), proc, what='both loops')
        assert not {'/joint_states', '/clock', '/reference'} & topics()  # none at the root
    for proc in runs.values():
        proc.send_signal(signal.SIGINT)
    for proc in runs.values():
        assert procs.wait(proc) == 0, procs.output(proc)
    first, second = (read_run(str(tmp_path / ns)) for ns in runs)
    n = min(len(first.time), len(second.time))
    assert n > 500
    for field in ('time', 'position', 'velocity', 'effort'):
        assert np.array_equal(getattr(first, field)[:n], getattr(second, field)[:n]), field
    commands = min(first.commands['smc'].values.shape[0], second.commands['smc'].values.shape[0])
    assert np.array_equal(first.commands['smc'].values[:commands],
                          second.commands['smc'].values[:commands])


def test_a_ros_bag_holds_every_node_s_parameters_and_can_be_repeated_from(procs, tmp_path):
    from controller_manager_msgs.srv import SwitchController
    from ros_helpers import call_service
    bag, again = tmp_path / 'ros', tmp_path / 'again'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0', '-p', 'smc:k:=[7.0, 6.0]',
                      '-p', 'reference.amplitude:=[0.8, 0.8]', '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        states = watcher.watch(JointState, '/joint_states')

        def run_on(count=300):
            reached = len(states) + count
            watcher.spin_until(lambda: len(states) > reached, sim, what=f'{count} steps')
        run_on()
        assert set_parameters(watcher, sim, '/smc', **{'lambda': [12.0, 12.0]}).successful
        run_on()
        assert set_parameters(watcher, sim, '/rbf_smc', gamma=60.0).successful  # out of the loop
        swap = SwitchController.Request(activate_controllers=['rbf_smc'],
                                        deactivate_controllers=['smc'])
        assert call_service(watcher, sim, SwitchController,
                            '/controller_manager/switch_controller', swap).ok
        run_on()
        assert set_parameters(watcher, sim, '/rbf_smc', kv=[40.0, 40.0]).successful
        run_on()
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    run = read_run(str(bag))
    params = run.run_config['params']
    assert params['smc']['ros__parameters']['k'] == [7.0, 6.0]  # the controller's own
    assert params['rbf_smc']['ros__parameters']['gamma'] == 100.0  # every controller's
    assert params['/**']['ros__parameters']['reference']['amplitude'] == [0.8, 0.8]
    changes = [(node, name, value) for _, node, name, value in run.parameter_changes]
    assert changes == [('/smc', 'lambda', [12.0, 12.0]), ('/rbf_smc', 'gamma', 60.0),
                       ('/rbf_smc', 'kv', [40.0, 40.0])]
    t_change = run.parameter_changes[0][0]
    text = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'smc_control'),
                           'analyze', str(bag)], capture_output=True, text=True, timeout=120)
    assert text.returncode == 0, text.stderr
    assert f"parameter change at t = {t_change:.3f} s: '/smc' 'lambda' = [12.0, 12.0]" in \
        text.stdout
    # the bag alone repeats the run, swap and gain changes included: the same numbers, to
    # the rounding of the reference (the reference node samples it point by point), as
    # test_lockstep_ros_run_equals_offline_simulation has it
    repeated = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'smc_control'),
                               'simulate', '--from-bag', str(bag), '--bag', str(again),
                               '--quiet'], capture_output=True, text=True, timeout=120)
    assert repeated.returncode == 0, repeated.stderr
    offline = read_run(str(again))
    assert len(offline.time) == len(run.time) and offline.switches == run.switches
    for field, tolerance in (('position', 1e-9), ('velocity', 1e-9), ('effort', 1e-6)):
        assert np.abs(getattr(run, field) - getattr(offline, field)).max() < tolerance, field
    for name in ('smc', 'rbf_smc'):  # over the recorded states: a SIGINT may come after a
        stamps = run.commands[name].time  # step's answer and before the step is recorded
        assert np.array_equal(stamps[stamps <= run.time[-1]], offline.commands[name].time)
    # each change is recorded at the step it took effect: one step more with the old gains
    # gives the same state but another effort
    from smc_control import config
    from smc_control.loop import single
    n = round(t_change * 1000)
    longer = single.simulate(config.build('arm', documents=[params]), duration=(n + 1) / 1000)
    assert np.abs(run.position[n] - longer.position()[n]).max() < 1e-9
    assert np.abs(run.effort[n] - longer.effort[n]).max() > 1e-3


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
