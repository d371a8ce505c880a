"""Hostile and failing peers over real DDS: garbage on every topic, silence, a killed recording."""

import math
import os
import re
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import TransformStamped
from lifecycle_msgs.msg import TransitionEvent
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterEvent
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from ros_helpers import record_until, seconds_of, wait_until, Watcher
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from smc_control import config
from smc_control.bag.reader import read_run
from smc_control.loop import single
from smc_control.nodes.endpoints import LATCHED_QOS, STEP_QOS
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

GARBAGE = [b'\x00\x01\x00\x00', b'\x00\x01\x00\x00' + bytes(range(7, 67)),
           b'\x00\x01\x00\x00\xff\xff\xff\x7f' + b'\x01' * 40]


def nan_state():
    msg = JointState(name=['joint1', 'joint2'], position=[math.nan, 0.0],
                     velocity=[0.0, math.inf], effort=[])
    msg.header.stamp.sec = 1
    return msg


def nan_reference():
    point = JointTrajectoryPoint(positions=[math.nan, 0.0], velocities=[0.0, 0.0],
                                 accelerations=[0.0, 0.0])
    msg = JointTrajectory(joint_names=['joint1', 'joint2'], points=[point])
    msg.header.stamp.sec = 1
    return msg


def nan_array(labels=()):
    msg = Float64MultiArray(data=[math.nan, 1.0])
    msg.layout.dim = [MultiArrayDimension(label=label, size=1, stride=1) for label in labels]
    return msg


def bad_joint_commands():
    """Stamped commands the plant must refuse: NaN, strange joints, stamps of no state."""
    def command(names, effort, sec=0, nanosec=0):
        msg = JointState(name=names, effort=effort)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        return msg
    return [command(['joint1', 'joint2'], [math.nan, 0.0]),
            command(['joint1', 'elbow'], [1.0, 1.0]),
            command(['joint1'], [1.0]),
            command(['joint1', 'joint2'], [1.0, 1.0], sec=1000),  # no state published yet
            command(['joint1', 'joint2'], [1.0, 1.0], nanosec=500_000)]  # between two steps


def malformed_labels():
    """Finite commands whose dim labels rclpy decodes and rosbags refuses (issue 25)."""
    msg = Float64MultiArray(data=[0.5, -0.5])
    msg.layout.dim = [MultiArrayDimension(label='ab', size=2, stride=2)]
    good = serialize_message(msg)
    at = good.index(b'ab\x00')
    no_nul = good[:at + 2] + b'x' + good[at + 3:]
    bad_utf8 = good[:at] + b'\xff' + good[at + 1:]
    return [no_nul, bad_utf8]


#: topic -> (type, QoS, the well-formed but invalid messages sent beside the garbage)
def stamped_event(sec, node):
    """Return a parameter change stamped ``sec`` s, said to be ``node``'s."""
    event = ParameterEvent(node=node, changed_parameters=[
        Parameter('k', value=[1.0, 1.0]).to_parameter_msg()])
    event.stamp.sec = sec
    return event


def nan_transforms():
    transform = TransformStamped(child_frame_id='link1')
    transform.header.frame_id = 'base_link'
    transform.transform.translation.x = float('nan')
    return TFMessage(transforms=[transform])


HOSTILE = {
    '/joint_states': (JointState, STEP_QOS, [nan_state()]),
    '/reference': (JointTrajectory, STEP_QOS, [nan_reference(), JointTrajectory()]),
    '/clock': (Clock, STEP_QOS, []),
    '/smc/commands': (Float64MultiArray, STEP_QOS,
                      [nan_array(), Float64MultiArray(data=[1.0, 2.0, 3.0])]
                      + malformed_labels()),
    '/smc/joint_commands': (JointState, STEP_QOS, bad_joint_commands()),
    '/smc/state': (Float64MultiArray, STEP_QOS, [nan_array(['s1', 's2']),
                                                 nan_array(['only one'])]),
    '/rbf_smc/state': (Float64MultiArray, STEP_QOS, [nan_array()]),
    '/arm_sim/active_controller': (String, LATCHED_QOS, []),
    # what the ROS-world change added: lifecycle events, parameter changes, transforms
    '/smc/transition_event': (TransitionEvent, STEP_QOS, []),
    '/smc/applied_parameters': (ParameterEvent, STEP_QOS, [stamped_event(10**9, '/smc'),
                                                           stamped_event(0, '/rbf_smc')]),
    '/parameter_events': (ParameterEvent, STEP_QOS, []),
    '/tf': (TFMessage, STEP_QOS, [TFMessage(), nan_transforms()]),
}


class Hostile:
    """A node of the test's on the run's domain, publishing bad bytes on every topic."""

    def __init__(self, domain):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('hostile', context=self.context)
        self.publishers = {topic: self.node.create_publisher(kind, topic, qos)
                           for topic, (kind, qos, _) in HOSTILE.items()}
        # a second, well-formed publisher of commands on the active controller's topic
        self.second = self.node.create_publisher(Float64MultiArray, '/smc/commands', STEP_QOS)
        self.sent = {}

    def send_round(self, valid_second=True):
        for topic, (_, _, invalid) in HOSTILE.items():
            for payload in GARBAGE + invalid:
                try:
                    self.publishers[topic].publish(payload)
                except RCLError:  # Fast DDS refuses bytes beyond a bounded type's size (Clock)
                    continue
                self.sent[topic] = self.sent.get(topic, 0) + 1
        if valid_second:
            self.second.publish(Float64MultiArray(data=[0.5, -0.5]))

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def read_independently(bag):
    """Decode every message of ``bag`` with the mcap library; return {topic: [message]}."""
    files = [name for name in os.listdir(bag) if name.endswith('.mcap')]
    assert len(files) == 1
    messages = {}
    with open(os.path.join(bag, files[0]), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append(decoded)
    return messages


def assert_only_valid(messages):
    """Every recorded message keeps the contract: right joints, finite values."""
    for msg in messages['/joint_states']:
        assert list(msg.name) == ['joint1', 'joint2']
        assert np.all(np.isfinite(np.concatenate([msg.position, msg.velocity, msg.effort])))
    for msg in messages.get('/reference', []):
        assert sorted(msg.joint_names) == ['joint1', 'joint2'] and msg.points
        point = msg.points[0]
        assert np.all(np.isfinite(np.concatenate([point.positions, point.velocities,
                                                  point.accelerations])))
    for topic, recorded in messages.items():
        if topic.endswith(('/commands', '/state')):
            for msg in recorded:
                assert np.all(np.isfinite(msg.data)), topic
                assert not msg.layout.dim or len(msg.layout.dim) == len(msg.data), topic
        if topic.endswith('/commands') and topic != '/smc/commands':
            assert all(len(msg.data) == 2 for msg in recorded), topic


def test_hostile_publisher_on_every_topic_neither_crashes_nor_lands_in_a_bag(procs, tmp_path):
    bag, recorded = tmp_path / 'plant', tmp_path / 'recorder'
    recorder = procs.start('recorder', '--ros-args', '-p', f'bag:={recorded}')
    hostile = Hostile(procs.domain)
    try:
        # until stopped: a realtime plant waits for nobody, and on a loaded host discovery
        # took seconds of a run of a fixed length
        sim = procs.start('arm_sim', '--ros-args', '-p', 'mode:=realtime',
                          '-p', 'duration:=0.0', '-p', f'bag:={bag}')
        wait_until(lambda: hostile.publishers['/smc/commands'].get_subscription_count() >= 2
                   and hostile.publishers['/clock'].get_subscription_count() >= 2,
                   what='the plant, the reference node and the recorder')
        rounds = 0
        while sim.poll() is None and rounds < 400:
            hostile.send_round()
            rounds += 1
            time.sleep(0.01)  # paces the flood; nothing is waited for
    finally:
        hostile.close()
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=120) == 0, procs.output(sim)
    recorder.send_signal(signal.SIGINT)
    assert procs.wait(recorder, timeout=60) == 0, procs.output(recorder)
    output = procs.output(sim)
    assert rounds == 400 and min(hostile.sent.get(topic, 0) for topic in HOSTILE) >= rounds
    assert 'rejected a message on /reference' in output
    assert 'rejected a message on /smc/joint_commands' in output
    assert 'rejected a message on /smc/commands' in output  # smc's commands are stamped
    assert 'rejected a message on /joint_states' in output  # by the controller nodes
    assert 'rejected a message on /clock' in output  # by the reference node
    assert 'publishers on the active command topic' in output
    assert 'rejected a message on /smc/applied_parameters' in output
    assert 'rejected a message on /smc/transition_event' in output
    assert "went 'inactive' from outside" not in output  # garbage took nothing out
    assert 'rejected a message on /tf' in procs.output(recorder)
    report = output[output.index('steps in'):]
    for topic in ('/reference', '/smc/state'):
        assert f'{topic}: ' in report
    plant = read_independently(bag)
    # every step it reports, however few a flooded, loaded host let it make (123 a second)
    steps = int(re.search(r'(\d+) steps in', output).group(1))
    assert len(plant['/joint_states']) == steps > 0
    assert_only_valid(plant)
    assert all(len(msg.data) == 2 for msg in plant['/smc/commands'])
    assert_only_valid(read_independently(recorded))
    run = read_run(str(bag))
    assert np.all(np.isfinite(run.position)) and np.all(np.isfinite(run.effort))
    assert run.loop_stats.column('publishers').max() >= 2
    assert 'rejected a message on' in procs.output(recorder)
    read_run(str(recorded), require_reference=False)


def test_lockstep_runs_stay_bit_identical_under_a_flood_of_invalid_messages(procs, tmp_path):
    # issue 25: a rejected (NaN) command used to answer its step, so a flooded lockstep run
    # took the previous effort for it: "2 late" and 50 N m off the deterministic run
    import threading
    offline = single.simulate(config.build('arm', 'smc'), duration=0.5)
    hostile = Hostile(procs.domain)
    runs, rounds, flooding = [], [0], threading.Event()

    def flood():  # invalid messages only, from before the plant starts to after it ends
        while flooding.is_set():
            hostile.send_round(valid_second=False)
            rounds[0] += 1
            time.sleep(0.01)  # the pace of the realtime flood above
    try:
        for attempt in range(2):
            bag = tmp_path / f'flooded{attempt}'
            rounds[0] = 0
            flooding.set()
            flooder = threading.Thread(target=flood)
            flooder.start()
            # lockstep paced to 5 s of wall time: the flood has matched the plant before the
            # run ends (a loaded host took over 2 s; the output checked below says it did),
            # and the pace changes nothing of what lockstep computes
            sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.5',
                              '-p', 'real_time_factor:=0.1', '-p', f'bag:={bag}')
            code = procs.wait(sim, timeout=180)
            flooding.clear()
            flooder.join()
            assert code == 0, procs.output(sim)
            assert rounds[0] > 20 and 'rejected a message on /smc/commands' in procs.output(sim)
            assert 'rejected a message on /smc/joint_commands' in procs.output(sim)
            assert '0 late, 0 missing' in procs.output(sim)
            runs.append(read_run(str(bag)))
    finally:
        flooding.clear()
        hostile.close()
    for run in runs:
        assert len(run.time) == 500
        assert np.abs(run.position - offline.position()).max() < 1e-9
        assert np.abs(run.effort - offline.effort).max() < 1e-6
    assert np.array_equal(runs[0].position, runs[1].position)
    assert np.array_equal(runs[0].effort, runs[1].effort)
    assert np.array_equal(runs[0].states['smc'].values, runs[1].states['smc'].values)


def test_lockstep_stops_when_the_controller_dies(procs, tmp_path):
    bag = tmp_path / 'orphan'
    # the peers first, and a peer timeout a loaded host's stalls do not reach: it also
    # bounds how long the plant waits for them
    procs.start('reference', '--ros-args', '-p', 'system:=arm')
    controller = procs.start('controller', '--ros-args', '-p', 'type:=smc')
    sim = procs.start('arm_sim', '--ros-args', '-p', 'plant_only:=true', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0', '-p', 'peer_timeout:=6.0',
                      '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        seen = watcher.watch(JointState, '/joint_states')
        watcher.spin_until(lambda: len(seen) > 500, sim, what='500 lockstep states')
    controller.kill()
    controller.wait()
    assert procs.wait(sim, timeout=60) == 1, procs.output(sim)
    output = procs.output(sim)
    assert 'smc has not answered step' in output and 'peer_timeout' in output
    run = read_run(str(bag))  # closed: readable
    assert len(run.time) > 500


def test_lockstep_without_its_controller_gives_up_at_start(procs, tmp_path):
    sim = procs.start('arm_sim', '--ros-args', '-p', 'plant_only:=true',
                      '-p', 'peer_timeout:=1.0', '-p', f'bag:={tmp_path / "never"}')
    assert procs.wait(sim, timeout=60) == 1, procs.output(sim)
    assert 'missing a publisher of /smc/commands' in procs.output(sim)
    assert not (tmp_path / 'never').exists()


def test_recording_killed_by_sigkill_is_recovered(procs, tmp_path):
    bag = tmp_path / 'killed'
    sim = record_until(procs, bag, 3001)
    sim.kill()
    sim.wait()
    partial = tmp_path / 'killed.partial'
    assert not bag.exists() and partial.is_dir()
    refused = subprocess.run([sys.executable, '-m', 'smc_control.cli', 'analyze', str(partial)],
                             capture_output=True, text=True, cwd=ROOT)
    assert refused.returncode == 2
    done = subprocess.run([sys.executable, '-m', 'smc_control.cli', 'recover', str(partial)],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert 'recovered' in done.stdout
    run = read_run(str(bag))
    # flushed every wall second: the killed run lost at most about that much
    assert len(run.time) > 1000
    assert np.all(np.diff(run.time) > 0) and np.all(np.isfinite(run.position))
    assert set(run.commands) == {'smc'}  # the active controller; the others are inactive


def test_two_plants_of_one_name_say_so_and_their_bags_report_it(procs, tmp_path):
    # issue 25: they applied each other's commands, exited 0 and analyzed as healthy
    first, second = tmp_path / 'first', tmp_path / 'second'
    # until stopped, and stopped once both have said so and have recorded steps: each
    # checks its namesakes once a second while it runs (at its first step too, before it
    # records one), and discovery between two processes took seconds on a loaded host (a
    # fresh-clone run's plants of 2 s, later of 4 s, never saw each other)
    with Watcher(procs.domain) as watcher:
        stamps, twice = set(), []

        def on_state(msg):  # a stamp past t = 0 seen twice: both have recorded a step
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            if stamp in stamps and stamp != (0, 0):
                twice.append(stamp)
            stamps.add(stamp)
        watcher.node.create_subscription(JointState, '/joint_states', on_state, 1000)
        sims = [procs.start('arm_sim', '--ros-args', '-p', 'mode:=realtime',
                            '-p', 'duration:=0.0', '-p', f'bag:={bag}')
                for bag in (first, second)]

        def said():
            return all('nodes are named /arm_sim on this domain' in procs.output(sim)
                       or sim.poll() is not None for sim in sims)
        watcher.spin_until(lambda: twice and said(), what='each plant to see its namesake')
    for sim in sims:
        sim.send_signal(signal.SIGINT)
    assert [procs.wait(sim, timeout=60) for sim in sims] == [0, 0]
    outputs = [procs.output(sim) for sim in sims]
    assert all('nodes are named /arm_sim on this domain' in text for text in outputs), outputs
    reports = []
    for bag in (first, second):
        done = subprocess.run([sys.executable, '-m', 'smc_control.cli', 'analyze', str(bag)],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        reports.append(done.stdout)
    assert any('WARNING: 2 plants of this name were on the domain' in text for text in reports)


def test_garbage_on_the_recorders_progress_topic_is_rejected_and_the_run_goes_on(
        procs, tmp_path):
    # the plant paces itself by /recorder/progress (wait_for_recorder): any node may publish
    # there, bytes that are no Clock, or a Clock from the future
    own, recorded = tmp_path / 'own', tmp_path / 'recorded'
    recorder = procs.start('recorder', '--ros-args', '-p', f'bag:={recorded}')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=procs.domain)
    node = Node('hostile_progress', context=context)
    try:
        progress = node.create_publisher(Clock, '/recorder/progress', STEP_QOS)
        # until stopped, paced: this node's discovery may take seconds on a loaded host, and
        # the flood must meet the run
        sim = procs.start('arm_sim', '--ros-args', '-p', 'wait_for_recorder:=true',
                          '-p', 'duration:=0.0', '-p', 'real_time_factor:=1.0',
                          '-p', f'bag:={own}')
        future = Clock()
        future.clock.sec = 10**6
        wait_until(lambda: progress.get_subscription_count() >= 1 or sim.poll() is not None,
                   what='the plant')
        sent = 0
        for _ in range(300):
            for payload in GARBAGE + [future]:
                try:
                    progress.publish(payload)
                except RCLError:  # Fast DDS refuses bytes beyond a bounded type's size
                    continue
                sent += 1
            time.sleep(0.005)
        # the run goes on past the flood: 200 more states
        states = []
        node.create_subscription(JointState, '/joint_states', states.append, STEP_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 60
        while len(states) <= 200 and sim.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert sim.poll() is None, procs.output(sim)  # the flood did not end the run
    assert len(states) > 200
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=120) == 0, procs.output(sim)
    recorder.send_signal(signal.SIGINT)
    assert procs.wait(recorder, timeout=60) == 0, procs.output(recorder)
    assert sent > 20 and 'rejected a message on /recorder/progress' in procs.output(sim)
    plant = read_independently(own)
    stamps = [seconds_of(m.header.stamp) for m in plant['/joint_states']]
    assert len(stamps) > 100 and np.allclose(np.diff(stamps), 1e-3)  # every step, in order
    assert_only_valid(plant)
    assert_only_valid(read_independently(recorded))
