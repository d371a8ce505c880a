"""The ROS 2 runtime over real DDS: separate processes, lockstep, swaps, faults, recording."""

import math
import os
import signal
import subprocess
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from ros_helpers import BIN, record_until, ros_env, seconds_of, wait_until, Watcher
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from smc_control import config
from smc_control.bag import contract
from smc_control.bag.reader import read_run
from smc_control.loop import single
from smc_control.nodes.endpoints import LATCHED_QOS
from std_msgs.msg import Float64MultiArray, String
from test_bag_format import check_format

pytestmark = pytest.mark.ros


def counts(bag):
    with Reader(bag) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def test_lockstep_ros_run_equals_offline_simulation(procs, tmp_path):
    # the implicit switching law with its time-delay estimate (issue 26), which carries a
    # memory from period to period, over ROS gives what it gives offline
    bag = tmp_path / 'ros'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'controller:=smc',
                      '-p', 'smc:switching:=implicit_tde', '-p', 'duration:=3.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    assert procs.wait(sim, timeout=300) == 0, procs.output(sim)
    ros = read_run(str(bag))
    offline = single.simulate(config.build('arm', 'smc', overrides={
        'smc.switching': 'implicit_tde'}), duration=3.0)
    assert len(ros.time) == 3000
    assert np.abs(ros.position - offline.position()).max() < 1e-9
    assert np.abs(ros.velocity - offline.velocity()).max() < 1e-9
    assert np.abs(ros.effort - offline.effort).max() < 1e-6
    # lockstep: every message of the active controller and the reference is in the bag; the
    # controllers out of the loop are inactive managed nodes and answer nothing
    topic_counts = counts(bag)
    for topic in ('/joint_states', '/reference', '/arm_sim/loop_stats'):
        assert topic_counts[topic] == 3000
    assert topic_counts['/clock'] == 300  # a tick every 10 steps (clock_rate 100 Hz)
    assert topic_counts['/smc/commands'] == topic_counts['/smc/state'] == 3000
    for name in ('rbf_smc', 'computed_torque', 'backstepping'):
        assert topic_counts.get(f'/{name}/commands', 0) == 0
    assert 'fresh commands, 0 late, 0 missing, 0 rejected' in procs.output(sim)
    # the bag is self-contained: the description, and every link's transform each step
    assert topic_counts['/tf'] == 3000 and topic_counts['/robot_description'] == 1
    messages = check_transforms(bag, ros)
    # Foxglove's own readers (npm: @mcap/core, @foxglove/rosmsg2-serialization) read the same
    foxglove = foxglove_messages(bag, '/robot_description', '/tf')
    assert foxglove['/robot_description'][0]['data'] == messages['/robot_description'][0].data
    assert len(foxglove['/tf']) == 3000
    for row in (0, 1500, 2999):
        for theirs, ours in zip(foxglove['/tf'][row]['transforms'],
                                messages['/tf'][row].transforms):
            assert theirs['child_frame_id'] == ours.child_frame_id
            t, r = theirs['transform']['translation'], theirs['transform']['rotation']
            assert [t['x'], t['y'], t['z'], r['x'], r['y'], r['z'], r['w']] == [
                ours.transform.translation.x, ours.transform.translation.y,
                ours.transform.translation.z, ours.transform.rotation.x,
                ours.transform.rotation.y, ours.transform.rotation.z,
                ours.transform.rotation.w]
    # and by the thesis arm's own geometry: link 1 turns by q1 about -y at the base, link 2
    # by q2 at its end (l1 = 1 m along link 1's x)
    for row in (100, 2999):
        (base, elbow) = messages['/tf'][row].transforms
        q1, q2 = ros.position[row]
        for transform, angle in ((base, q1), (elbow, q2)):
            r = transform.transform.rotation
            np.testing.assert_allclose([r.x, r.y, r.z, r.w],
                                       [0.0, -math.sin(angle / 2), 0.0, math.cos(angle / 2)],
                                       atol=1e-12)
        t = elbow.transform.translation
        assert (elbow.header.frame_id, elbow.child_frame_id) == ('link1', 'link2')
        np.testing.assert_allclose([t.x, t.y, t.z], [1.0, 0.0, 0.0], atol=1e-12)


def foxglove_messages(bag, *topics) -> dict:
    """Decode ``topics`` of a bag with Foxglove's readers (``test/js``, from npm)."""
    import json
    script = os.path.join(os.path.dirname(__file__), 'js', 'decode.mjs')
    done = subprocess.run(['node', script, str(next(bag.glob('*.mcap'))), *topics],
                          capture_output=True, text=True, timeout=120, check=True)
    out = {topic: [] for topic in topics}
    for line in done.stdout.splitlines():
        record = json.loads(line)
        out[record['topic']].append(record['message'])
    return out


def check_transforms(bag, run):
    """Check a bag's /tf, read by mcap_ros2, against Pinocchio's kinematics of its description."""
    import pinocchio
    from smc_control.models.link_frames import LinkFrames
    mcap_file = next(bag.glob('*.mcap'))
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        messages = {c.topic: [] for c in reader.get_summary().channels.values()}
        for _, channel, _, decoded in reader.iter_decoded_messages(
                topics=['/tf', '/tf_static', '/robot_description']):
            messages[channel.topic].append(decoded)
    description = messages['/robot_description'][0].data
    frames = LinkFrames(description, run.joint_names)
    model = pinocchio.buildModelFromXML(description)
    data = model.createData()
    static = {t.child_frame_id: t for m in messages.get('/tf_static', []) for t in m.transforms}
    for row in (0, len(run.time) // 2, len(run.time) - 1):
        message = messages['/tf'][row]
        stamp = message.transforms[0].header.stamp
        assert seconds_of(stamp) == pytest.approx(run.time[row], abs=1e-12)
        # compose the chain from the base, as a TF listener does
        placement = {frames.pairs[0][0]: pinocchio.SE3.Identity()}
        for transform in list(message.transforms) + list(static.values()):
            t, r = transform.transform.translation, transform.transform.rotation
            step = pinocchio.XYZQUATToSE3(np.array([t.x, t.y, t.z, r.x, r.y, r.z, r.w]))
            placement[transform.child_frame_id] = placement[transform.header.frame_id] * step
        q = run.position[row][[list(run.joint_names).index(n) for n in list(model.names)[1:]]]
        pinocchio.framesForwardKinematics(model, data, q)
        for link, got in placement.items():
            expected = data.oMf[model.getFrameId(link)]
            np.testing.assert_allclose(got.homogeneous, expected.homogeneous, atol=1e-12)
    return messages


def test_plant_and_controller_in_separate_processes_track(procs, tmp_path):
    bag = tmp_path / 'split'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'plant_only:=true',
                      '-p', 'controller:=rbf_smc', '-p', 'duration:=3.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    procs.start('reference', '--ros-args', '-p', 'system:=arm')
    procs.start('controller', '--ros-args', '-p', 'system:=arm', '-p', 'type:=rbf_smc',
                '-p', 'kv:=[80.0, 80.0]')
    assert procs.wait(sim, timeout=300) == 0, procs.output(sim)
    run = read_run(str(bag))
    assert set(run.commands) == {'rbf_smc'}
    last = run.time >= 2.0
    assert np.sqrt(np.mean(run.error[last] ** 2, axis=0)).max() < 0.02
    offline = single.simulate(config.build('arm', 'rbf_smc', overrides={
        'plant.model': 'point_mass', 'plant.friction': False, 'plant.disturbance': False,
        'rbf_smc.kv': [80.0, 80.0]}), duration=3.0)
    assert np.abs(run.position - offline.position()).max() < 1e-9


def test_runtime_swap_is_applied_recorded_and_validated(procs, tmp_path):
    bag = tmp_path / 'swap'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    switch = [f'{BIN}/switch_controller', '--node', '/arm_sim']
    with Watcher(procs.domain) as watcher:
        # /clock, not /joint_states: at 1 kHz and more this Python watcher fell behind the
        # states by over a second on a loaded host, and its times with it
        clock = watcher.watch(Clock, '/clock')
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        answers = watcher.watch(JointState, '/rbf_smc/joint_commands')
        refused = subprocess.run(switch + ['bogus'], capture_output=True, text=True,
                                 env=procs_env(procs), timeout=60)
        assert refused.returncode == 1
        assert 'no publisher on /bogus/commands' in refused.stderr
        watcher.spin_until(lambda: clock, sim, what='a tick')
        past = subprocess.run(switch + ['rbf_smc', '--at', '0'], capture_output=True,
                              text=True, env=procs_env(procs), timeout=60)
        assert past.returncode == 1 and 'switch_at 0 s has passed' in past.stderr, past.stderr
        done = subprocess.run(switch + ['rbf_smc'], capture_output=True, text=True,
                              env=procs_env(procs), timeout=60)
        assert done.returncode == 0, done.stderr
        # run on under rbf_smc for 1.5 simulated seconds, then stop
        watcher.spin_until(lambda: active and active[-1].data == 'rbf_smc', sim, what='switch')
        # count from the step rbf_smc first answered, by its stamp: the watcher takes one
        # message of each topic in turn, so the ticks queued for it lagged the answers by
        # over a second of simulated time on a loaded host
        watcher.spin_until(lambda: answers, sim, what="rbf_smc's first answer")
        seen = seconds_of(answers[0].header.stamp)
        watcher.spin_until(lambda: seconds_of(clock[-1].clock) > seen + 1.5, sim,
                           what='1.5 s more')
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=60) == 0, procs.output(sim)
    run = read_run(str(bag))
    assert [name for _, name in run.switches] == ['smc', 'rbf_smc']
    switch_time = run.switches[1][0]
    assert 0.0 < switch_time < run.time[-1] - 0.1
    # after the switch the applied effort is rbf_smc's command, before it smc's
    after = run.time >= switch_time
    rbf = run.commands['rbf_smc'].sample_at(run.time[after])
    assert np.array_equal(run.effort[after], rbf)
    before = run.time < switch_time
    smc = run.commands['smc'].sample_at(run.time[before])
    assert np.array_equal(run.effort[before], smc)
    # each answered only while active: smc up to the swap, rbf_smc from it on
    assert run.commands['smc'].time.max() < switch_time <= run.commands['rbf_smc'].time.min()
    state = run.states['rbf_smc']
    assert state.time.min() == switch_time and state.column('w_norm')[-1] > 0.0


def swapped_run(procs, bag, swaps):
    """
    Run 2 s of lockstep with ``swaps`` (name, t, strictness) requested before it starts.

    The plant waits for smc and the reference, which start only once the
    requests are accepted: a request never races the loop, so the runs can be
    compared.
    """
    from smc_control.nodes.switch import set_controller
    sim = procs.start('arm_sim', '--ros-args', '-p', 'plant_only:=true', '-p', 'duration:=2.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    procs.start('controller', '--ros-args', '-p', 'system:=arm', '-p', 'type:=rbf_smc')
    with Watcher(procs.domain) as watcher:
        for name, at, strictness in swaps:
            deadline = time.monotonic() + 60.0
            while True:  # until the plant, too, has discovered rbf_smc
                ok, reason = set_controller(watcher.node, '/arm_sim', name, timeout=60.0,
                                            executor=watcher.executor, at=at,
                                            strictness=strictness)
                if ok or 'no publisher' not in reason or time.monotonic() > deadline:
                    break
                watcher.executor.spin_once(timeout_sec=0.1)
            assert ok, reason
    procs.start('controller', '--ros-args', '-p', 'system:=arm', '-p', 'type:=smc')
    procs.start('reference', '--ros-args', '-p', 'system:=arm')
    assert procs.wait(sim, timeout=300) == 0, procs.output(sim)
    procs.stop_all()  # the next run starts its own controllers
    return read_run(str(bag))


def test_a_swap_lands_on_its_stated_step_and_a_repeated_run_is_identical(procs, tmp_path):
    swaps = [('rbf_smc', 0.75, 'strict'), ('bogus', 1.5, 'best_effort')]
    runs = [swapped_run(procs, tmp_path / f'run{i}', swaps) for i in range(2)]
    for run in runs:
        # the first step at or after each requested time, not a step later
        assert run.switches == [(0.0, 'smc'), (0.75, 'rbf_smc'), (1.5, 'none')]
        assert run.commands['smc'].time.max() == pytest.approx(0.749)
        assert run.commands['rbf_smc'].time.min() == 0.75
        assert run.commands['rbf_smc'].time.max() == pytest.approx(1.499)
        # best effort: bogus never came, rbf_smc was deactivated, the plant ran passive
        assert np.all(run.effort[run.time >= 1.5] == 0.0)
        middle = (run.time >= 0.75) & (run.time < 1.5)
        assert np.array_equal(run.effort[middle],
                              run.commands['rbf_smc'].sample_at(run.time[middle]))
    first, second = runs
    for field in ('position', 'velocity', 'effort'):
        assert np.array_equal(getattr(first, field), getattr(second, field)), field
    for name in ('smc', 'rbf_smc'):
        assert np.array_equal(first.states[name].values, second.states[name].values), name


def procs_env(procs):
    return ros_env(procs.domain)


def test_gain_changes_are_validated_over_the_parameter_service(procs):
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=1.0')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=procs.domain)
    node = Node('gain_tester', context=context)
    try:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        client = node.create_client(SetParameters, '/smc/set_parameters')
        assert client.wait_for_service(timeout_sec=60.0)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def call(name, value, service=client):
            future = service.call_async(SetParameters.Request(
                parameters=[Parameter(name, value=value).to_parameter_msg()]))
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            return future.result().results[0]
        bad = call('k', [-1.0, 1.0])
        assert not bad.successful and 'k must be >= 0' in bad.reason
        good = call('k', [2.0, 2.0])
        assert good.successful
        frozen = call('lambda', 'x')
        assert not frozen.successful
        # names rclpy cannot turn into a topic (issue 25: a 250-character one killed the
        # plant in count_publishers) are refused in one line, and the plant runs on
        plant = node.create_client(SetParameters, '/arm_sim/set_parameters')
        assert plant.wait_for_service(timeout_sec=60.0)
        for name in ('a' * 250, 'b' * 10_000, 'c' * 64, 'x/y', ''):
            refused = call('controller', name, plant)
            assert not refused.successful and '\n' not in refused.reason, name[:10]
            assert len(refused.reason) < 400
        # what a running plant cannot apply is read-only, not accepted and ignored (issue 25)
        for name, value in (('plant.m1', 5.0), ('reference.amplitude', [3.0, 3.0]),
                            ('mode', 'lockstep'), ('initial_state', [0.0] * 4)):
            refused = call(name, value, plant)
            assert not refused.successful and 'read-only' in refused.reason, name
        assert call('duration', 0.0, plant).successful  # one it applies
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert sim.poll() is None


class CommandSender:
    """A real node that publishes (good and bad) commands on /smc/commands."""

    def __init__(self, domain):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('command_sender', context=self.context)
        self.pub = self.node.create_publisher(Float64MultiArray, '/smc/commands', 100)

    def send(self, values, count, rate=500.0):
        for _ in range(count):
            self.pub.publish(Float64MultiArray(data=[float(v) for v in values]))
            time.sleep(1.0 / rate)

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def test_bad_commands_are_rejected_and_the_watchdog_zeroes_effort(procs, tmp_path):
    bag, recorded = tmp_path / 'faults', tmp_path / 'recorded'
    recorder = procs.start('recorder', '--ros-args', '-p', f'bag:={recorded}')
    sender = CommandSender(procs.domain)
    try:
        with Watcher(procs.domain) as watcher:
            stats = watcher.watch(Float64MultiArray, '/arm_sim/loop_stats')
            wait_until(lambda: sender.pub.get_subscription_count() >= 1, what='the recorder')
            # until stopped: the plant subscribes to plain commands once it has seen their
            # publisher, which can take it seconds of its realtime run on a loaded host
            sim = procs.start('arm_sim', '--ros-args', '-p', 'plant_only:=true',
                              '-p', 'mode:=realtime', '-p', 'duration:=0.0',
                              '-p', 'watchdog_periods:=50', '-p', f'bag:={bag}',
                              '-p', 'plant.g:=0.0')
            wait_until(lambda: sender.pub.get_subscription_count() >= 2,
                       what='plant subscription')
            # and the recorder subscribed to the plant's states: it finds topics on its own
            # time, and a loaded host's recorder had none of this run's states recorded
            watcher.spin_until(lambda: watcher.node.count_subscribers(contract.JOINT_STATES),
                               sim, what="the recorder's subscription to the states")
            sender.send([1.0, 0.5], 200)
            sender.send([math.nan, 0.0], 3)
            sender.send([1.0, 0.5, 2.0], 2)
            sender.send([math.inf, 0.0], 2)
            for _ in range(2):  # bytes that are no Float64MultiArray at all
                sender.pub.publish(b'\x00\x01\x00\x00\x05\x00\x00\x00')
            # silence until the watchdog has tripped after the 9 rejects (50 periods without a
            # valid command: steps, not wall time, which a loaded host stretches), then
            # commands again until it has released (stats: ... rejected, watchdog, ...)

            def after_the_rejects(watchdog, since=0):
                return next((i for i, m in enumerate(stats) if i >= since
                             and m.data[4] == 9.0 and m.data[5] == watchdog), None)
            watcher.spin_until(lambda: after_the_rejects(1.0) is not None, sim, timeout=60,
                               what='the watchdog to trip')
            good, deadline = 200, time.monotonic() + 60
            while after_the_rejects(0.0, after_the_rejects(1.0)) is None:
                assert time.monotonic() < deadline, 'the watchdog did not release'
                sender.send([1.0, 0.5], 10)
                good += 10
                for _ in range(200):
                    watcher.executor.spin_once(timeout_sec=0.0)
            released = len(stats)  # 200 steps more: the recorder has matched the states by then
            watcher.spin_until(lambda: len(stats) > released + 200, sim, what='200 more steps')
    finally:
        sender.close()
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=60) == 0, procs.output(sim)
    recorder.send_signal(signal.SIGINT)
    assert procs.wait(recorder, timeout=60) == 0, procs.output(recorder)
    # neither bag holds the undecodable or invalid commands: both read back
    recorded_run = read_run(str(recorded), require_reference=False)
    # (a generic recorder does not know the plant's input count: the two 3-value
    # commands are well-formed for it)
    assert 0 < len(recorded_run.commands['smc'].time) <= good + 2
    assert 'rejected a message on /smc/commands' in procs.output(recorder)
    output = procs.output(sim)
    assert '9 rejected' in output and 'watchdog' in output
    run = read_run(str(bag), require_reference=False)
    assert np.all(np.isfinite(run.position)) and np.all(np.isfinite(run.effort))
    topic_counts = counts(bag)
    # realtime: a tick every step (a loaded host's run may have fallen behind real time)
    assert topic_counts['/clock'] == topic_counts['/joint_states'] > 0
    assert set(np.unique(run.effort[:, 0])) <= {0.0, 1.0}
    stats = run.loop_stats
    rejected = stats.column('rejected')
    assert rejected[-1] == 9
    watchdog = stats.column('watchdog')
    tripped = np.flatnonzero(watchdog == 1.0)
    assert tripped.size > 0
    assert np.all(run.effort[np.isin(run.time, stats.time[tripped])] == 0.0)
    # commands came back after the trip that followed the rejects: the watchdog released
    # and the effort returned
    first_trip = stats.time[np.flatnonzero((watchdog == 1.0) & (rejected == 9))[0]]
    released = (stats.time > first_trip) & (watchdog == 0.0)
    assert released.any()
    assert np.any(run.effort[np.isin(run.time, stats.time[released]), 0] == 1.0)


def test_killed_controller_trips_the_watchdog(procs, tmp_path):
    bag = tmp_path / 'killed'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'plant_only:=true', '-p', 'mode:=realtime',
                      '-p', 'duration:=0.0', '-p', f'bag:={bag}', '-p', 'plant.g:=0.0')
    procs.start('reference', '--ros-args', '-p', 'system:=arm')
    controller = procs.start('controller', '--ros-args', '-p', 'type:=smc')
    with Watcher(procs.domain) as watcher:
        seen = watcher.watch(JointState, '/smc/joint_commands')
        stats = watcher.watch(Float64MultiArray, '/arm_sim/loop_stats')
        watcher.spin_until(lambda: len(seen) > 200, sim, what='controller commands')
        controller.kill()
        controller.wait()
        # on a loaded host the plant falls behind and the dead controller's backlog of
        # commands still arrives after a first trip (a returning command ends it): wait
        # until it has held for 50 steps
        watcher.spin_until(lambda: len(stats) > 50 and all(m.data[5] == 1.0
                                                           for m in stats[-50:]),
                           sim, timeout=30, what='the watchdog to hold')
    sim.send_signal(signal.SIGTERM)
    assert procs.wait(sim, timeout=60) == 0
    assert 'watchdog: no command from smc' in procs.output(sim)
    run = read_run(str(bag))
    assert run.effort[-1].tolist() == [0.0, 0.0]


def test_sigint_leaves_a_readable_bag(procs, tmp_path):
    bag = tmp_path / 'interrupted'
    # interrupt a recording that is well under way: after 300 published states
    sim = record_until(procs, bag, 300)
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=60) == 0, procs.output(sim)
    topic_counts = counts(bag)
    assert topic_counts['/joint_states'] > 50
    assert topic_counts['/clock'] == -(-topic_counts['/joint_states'] // 10)  # ticks
    mcap_file = next(bag.glob('*.mcap'))
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        names = {channel.topic for _, channel, _, _ in reader.iter_decoded_messages(
            topics=['/joint_states', '/smc/commands'])}
    assert names == {'/joint_states', '/smc/commands'}
    run = read_run(str(bag))
    assert len(run.time) == topic_counts['/joint_states']


def test_standalone_recorder_writes_the_contract(procs, tmp_path):
    recorded, own = tmp_path / 'recorded', tmp_path / 'own'
    recorder = procs.start('recorder', '--ros-args', '-p', f'bag:={recorded}')
    # paced until stopped, and stopped once the recorder has had a second of it: DDS
    # discovery between two processes started together took over 2 s at times, and a 1 s
    # run was over before the recorder saw it (a second from the first state it reports:
    # on a loaded host that was 2.7 s into the run)
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=1.0', '-p', f'bag:={own}')
    with Watcher(procs.domain) as watcher:
        progress = watcher.watch(Clock, '/recorder/progress')
        watcher.spin_until(lambda: progress and seconds_of(progress[-1].clock)
                           - seconds_of(progress[0].clock) > 1.0, sim, what='a second recorded')
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=120) == 0, procs.output(sim)
    recorder.send_signal(signal.SIGINT)  # what is still in flight is simply not compared
    assert procs.wait(recorder, timeout=60) == 0, procs.output(recorder)
    run, reference = read_run(str(recorded)), read_run(str(own))
    assert run.system == 'arm' and len(run.time) > 500
    # the recorder realigns the live effort (previous step's) to the contract: at every
    # stamp but the last it equals what the plant itself recorded as applied (the plant,
    # stopped, does not record the state it published last; the recorder has it)
    both = run.time <= reference.time[-1]
    assert np.count_nonzero(~both) <= 1
    index = np.searchsorted(reference.time, run.time[both])
    assert np.array_equal(reference.time[index], run.time[both])
    assert np.array_equal(run.effort[both][:-1], reference.effort[index][:-1])
    assert np.array_equal(run.position[both], reference.position[index])
    assert set(run.commands) == {'smc'}  # the others are inactive: they answer nothing
    # smc's stamped commands, recorded as the contract has them, at their states' stamps
    mine, theirs = run.commands['smc'], reference.commands['smc']
    common = np.intersect1d(mine.time, theirs.time)
    assert common.size > 500
    assert np.array_equal(mine.sample_at(common), theirs.sample_at(common))
    # both bags keep the QoS their topics were offered with, as rosbag2 Jazzy does
    for bag in (own, recorded):
        topics = check_format(bag)
        assert topics['/arm_sim/active_controller']['offered_qos_profiles'][0][
            'durability'] == 'transient_local'
    # the recorder keeps one profile per publisher it found
    for topic in ('/joint_states', '/smc/commands'):
        assert len(check_format(recorded)[topic]['offered_qos_profiles']) == 1
    # it records the live /tf, as the plant records its own: the same bytes at each stamp
    transforms = [raw_messages(bag, '/tf') for bag in (recorded, own)]
    common = transforms[0].keys() & transforms[1].keys()
    assert len(common) > 500
    assert all(transforms[0][t] == transforms[1][t] for t in common)


def raw_messages(bag, topic) -> dict:
    """Return {log time [ns]: serialized bytes} of ``topic`` in ``bag`` (rosbags' reader)."""
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return {t: bytes(data) for _, t, data in reader.messages(connections=connections)}


def test_existing_bag_and_bad_parameters_are_refused(procs, tmp_path):
    bag = tmp_path / 'exists'
    bag.mkdir()
    sim = procs.start('arm_sim', '--ros-args', '-p', f'bag:={bag}', '-p', 'duration:=1.0')
    assert procs.wait(sim, timeout=60) == 2
    assert 'exists already' in procs.output(sim)
    assert list(bag.iterdir()) == []
    bad = procs.start('arm_sim', '--ros-args', '-p', 'plant.m1:=-1.0')
    assert procs.wait(bad, timeout=60) == 2
    assert 'plant.m1' in procs.output(bad) or 'm1 must be >=' in procs.output(bad)


@pytest.mark.parametrize('executable', ['controller', 'reference'])
def test_thread_priority_puts_every_thread_under_sched_fifo(procs, executable):
    node = procs.start(executable, '--ros-args', '-p', 'thread_priority:=20')
    wait_until(lambda: 'SCHED_FIFO' in procs.output(node), what='the priority log')
    threads = [int(t) for t in os.listdir(f'/proc/{node.pid}/task')]
    assert len(threads) > 1  # the DDS threads as well as the main one
    if 'could not set' in procs.output(node):  # not permitted here: said, and unchanged
        assert all(os.sched_getscheduler(t) == os.SCHED_OTHER for t in threads)
    else:
        assert all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in threads)
        assert all(os.sched_getparam(t).sched_priority == 20 for t in threads)
    plain = procs.start('reference', '--ros-args', '-p', 'system:=arm')
    wait_until(lambda: len(os.listdir(f'/proc/{plain.pid}/task')) > 1, what='DDS threads')
    assert os.sched_getscheduler(plain.pid) == os.SCHED_OTHER


def test_a_swap_stated_at_start_lands_on_its_step_and_a_bad_one_is_refused(procs, tmp_path):
    bag = tmp_path / 'stated'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=1.0',
                      '-p', 'real_time_factor:=0.0', '-p', 'switch_to:=computed_torque',
                      '-p', 'switch_at:=0.5', '-p', f'bag:={bag}')
    bad = procs.start('arm_sim', '--ros-args', '-p', 'switch_to:=9lives',
                      '-r', '__node:=not_this_plant')
    assert procs.wait(bad, timeout=60) == 2
    assert 'switch_to' in procs.output(bad) and 'Traceback' not in procs.output(bad)
    assert procs.wait(sim, timeout=300) == 0, procs.output(sim)
    run = read_run(str(bag))
    assert run.switches == [(0.0, 'smc'), (0.5, 'computed_torque')]
    assert run.commands['computed_torque'].time.min() == 0.5


def lifecycle_state(watcher, name):
    """Return the lifecycle state label of controller ``name``, asked over its service."""
    from lifecycle_msgs.srv import GetState
    client = watcher.node.create_client(GetState, f'/{name}/get_state')
    assert client.wait_for_service(timeout_sec=60.0)
    future = client.call_async(GetState.Request())
    watcher.spin_until(future.done, what=f'the state of {name}')
    return future.result().current_state.label


def change_state(watcher, name, transition):
    """Send ``name`` the lifecycle_msgs ``transition``; return whether it succeeded."""
    from lifecycle_msgs.srv import ChangeState
    client = watcher.node.create_client(ChangeState, f'/{name}/change_state')
    assert client.wait_for_service(timeout_sec=60.0)
    future = client.call_async(ChangeState.Request(transition=transition))
    watcher.spin_until(future.done, what=f'the answer of {name}')
    return future.result().success


def test_controllers_are_managed_nodes_the_swap_activates_and_deactivates(procs):
    """Only the active controller answers; a swap activates the next and deactivates the old."""
    from lifecycle_msgs.msg import Transition
    # paced at 250 steps/s: faster, this watcher (a Python executor serving three topics)
    # fell behind the publishers' 100-deep queues on a loaded machine and lost messages
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.25')
    with Watcher(procs.domain) as watcher:
        states = watcher.watch(JointState, '/joint_states')
        smc = watcher.watch(JointState, '/smc/joint_commands')
        rbf = watcher.watch(JointState, '/rbf_smc/joint_commands')
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        watcher.spin_until(lambda: len(smc) > 500, sim, what='500 smc commands')
        assert rbf == []  # inactive: it holds the states instead of answering them
        assert [lifecycle_state(watcher, name) for name in ('smc', 'rbf_smc', 'backstepping')] \
            == ['active', 'inactive', 'inactive']
        # requests any node may send: a transition id this state has none for, an unknown
        # label; each is refused and the controller runs on (rclpy's service would raise)
        assert not change_state(watcher, 'smc', Transition(id=Transition.TRANSITION_CONFIGURE))
        assert not change_state(watcher, 'smc', Transition(id=250))
        assert not change_state(watcher, 'rbf_smc', Transition(label='fly'))
        done = subprocess.run([f'{BIN}/switch_controller', '--node', '/arm_sim', 'rbf_smc'],
                              capture_output=True, text=True, env=procs_env(procs), timeout=60)
        assert done.returncode == 0, done.stderr
        watcher.spin_until(lambda: active and active[-1].data == 'rbf_smc', sim, what='swap')
        assert [lifecycle_state(watcher, name) for name in ('smc', 'rbf_smc')] \
            == ['inactive', 'active']
        swapped = len(states)
        # what smc sent before the swap may still be queued here: let it drain first
        watcher.spin_until(lambda: len(states) > swapped + 1000, sim, what='1000 more steps')
        smc_after, rbf_after = len(smc), len(rbf)
        watcher.spin_until(lambda: len(states) > swapped + 1500, sim, what='500 more steps')
        # the lockstep loop went on, so rbf_smc answered every one of those 500 steps (the
        # plant waits for it); this watcher may miss some of its messages on a loaded host
        # (two loaded suite runs saw 217 and 416 of 500), not all; smc is inactive
        assert len(rbf) - rbf_after >= 150 and len(smc) == smc_after
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=60) == 0, procs.output(sim)


def answer_of(step):
    """Return the effort a stamped test controller answers step ``step`` with [N m]."""
    return [10.0 * math.sin(0.01 * step), -5.0 + 0.01 * step]


def test_stamped_commands_answer_the_state_of_their_stamp_wherever_they_arrive(procs, tmp_path):
    # issue 24: commands used to be credited to the step in which they arrive, so an answer
    # resent by a nudge that arrived after the next state answered that state too
    bag = tmp_path / 'stamped'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'plant_only:=true', '-p', 'controller:=mine',
                      '-p', 'duration:=0.2',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    procs.start('reference', '--ros-args', '-p', 'system:=arm')
    with Watcher(procs.domain) as watcher:
        node = watcher.node
        stamped = node.create_publisher(JointState, '/mine/joint_commands', 100)
        plain = node.create_publisher(Float64MultiArray, '/mine/commands', 100)
        dt_ns = 1_000_000

        def command(step, effort):
            msg = JointState(name=['joint1', 'joint2'], effort=effort)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(step * dt_ns, 10**9)
            return msg

        def answer(state):
            step = round((state.header.stamp.sec * 10**9 + state.header.stamp.nanosec) / dt_ns)
            if step >= 2:
                stamped.publish(command(step - 1, answer_of(step - 1)))  # a resent answer
                stamped.publish(command(step - 2, [99.0, 99.0]))  # older than the one held
            stamped.publish(command(step + 1, [77.0, 77.0]))  # a state not published yet
            plain.publish(Float64MultiArray(data=[55.0, 55.0]))  # refused: stamped ones came
            # the answer, in the order of the plant's inputs reversed: names say which is which
            msg = command(step, answer_of(step)[::-1])
            msg.name = ['joint2', 'joint1']
            stamped.publish(msg)
        node.create_subscription(JointState, '/joint_states', answer, 100)
        watcher.spin_until(lambda: sim.poll() is not None, timeout=180, what='the run')
    output = procs.output(sim)
    assert sim.returncode == 0, output
    assert '200 fresh commands, 0 late, 0 missing' in output
    assert 'stale (answers older than the one held)' in output
    assert 'rejected a message on /mine/joint_commands' in output  # the future stamp
    assert 'rejected a message on /mine/commands' in output
    run = read_run(str(bag), require_reference=False)
    expected = np.array([answer_of(step) for step in range(200)])
    assert np.array_equal(run.effort, expected)
    commands = run.commands['mine']
    assert np.array_equal(commands.time, run.time)  # one answer a step, at its state's stamp
    assert np.array_equal(commands.values, expected)
