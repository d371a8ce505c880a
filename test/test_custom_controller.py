"""A controller node the package did not start, swapped in live: the PD example."""

import signal
import subprocess
import time

import numpy as np
import pytest
from ros_helpers import BIN, ros_env, Watcher
from sensor_msgs.msg import JointState
from smc_control.analysis.report import analyze
from smc_control.bag.reader import read_run
from smc_control.nodes.endpoints import LATCHED_QOS
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros


def switch(procs, name):
    return subprocess.run([f'{BIN}/switch_controller', '--node', '/arm_sim', name],
                          capture_output=True, text=True, env=ros_env(procs.domain),
                          timeout=60)


def swap_in_pd(procs, watcher, sim, steps):
    """Refuse pd before it runs; start it in its own process; swap it in; run ``steps``."""
    states = watcher.watch(JointState, '/joint_states')
    active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
    watcher.spin_until(lambda: len(states) > 200, sim, what='the run to start')
    refused = switch(procs, 'pd')
    assert refused.returncode == 1 and 'no publisher on /pd/commands' in refused.stderr
    pd = procs.start('pd_controller', '--ros-args', '-p', 'kp:=[2500.0, 2500.0]',
                     '-p', 'kd:=[100.0, 100.0]')
    watcher.spin_until(lambda: watcher.node.count_publishers('/pd/commands') > 0, sim,
                       what='the pd publisher')
    # any node may publish on its topics: malformed messages are ignored, not fatal
    bad_state = watcher.node.create_publisher(JointState, '/joint_states', 10)
    bad_reference = watcher.node.create_publisher(JointTrajectory, '/reference', 10)

    def ignored():
        # sent until pd has them: it may match these publishers a while after the plant
        bad_state.publish(JointState(name=['joint1', 'joint2'], position=[0.0],
                                     velocity=[float('nan'), 0.0]))
        bad_reference.publish(JointTrajectory(joint_names=['joint1'],
                                              points=[JointTrajectoryPoint(positions=[])]))
        log = procs.output(pd)
        return ('ignored a malformed message on /joint_states' in log
                and 'ignored a malformed message on /reference' in log)
    watcher.spin_until(ignored, sim, what='pd to ignore the malformed messages')
    # the plant discovers the publisher on its own time: until then it refuses the name
    for _ in range(40):
        done = switch(procs, 'pd')
        if done.returncode == 0 or 'no publisher' not in done.stderr:
            break
        time.sleep(0.25)
    assert done.returncode == 0, done.stderr
    watcher.spin_until(lambda: active and active[-1].data == 'pd', sim, what='the swap')
    swapped_at = len(states)
    watcher.spin_until(lambda: len(states) > swapped_at + steps, sim, what=f'{steps} states')
    assert pd.poll() is None
    return pd


def check_pd_took_over(bag, realtime=False):
    run = read_run(str(bag))
    assert [name for _, name in run.switches] == ['smc', 'pd']
    t_swap = run.switches[1][0]
    after = run.time >= t_swap + 0.01
    limit = run.run_config['params']['arm_sim']['ros__parameters']['effort_limit']
    applied = np.clip(run.commands['pd'].sample_at(run.time[after]), -limit, limit)
    # where the watchdog held the effort at zero (a starved pd, in realtime), it is zero
    stats = run.loop_stats.sample_at(run.time[after])
    held = stats[:, run.loop_stats.labels.index('watchdog')] > 0
    assert realtime or not held.any()  # lockstep waits for every command
    applied[held] = 0.0
    wrong = np.flatnonzero(~np.isclose(run.effort[after], applied).all(axis=1))
    assert wrong.size == 0, [(run.time[after][i], run.effort[after][i], applied[i],
                              dict(zip(run.loop_stats.labels, stats[i]))) for i in wrong[:5]]
    settled = run.time >= t_swap + 0.5
    rmse = np.sqrt(np.mean(run.error[settled] ** 2, axis=0))
    assert rmse.max() < 0.05  # the reference swings by 1 rad: PD tracks it
    segments = analyze(run)['segments']  # analyzed like any other segment
    assert [segment['controller'] for segment in segments] == ['smc', 'pd']
    assert segments[1]['joints']['joint1']['tracking']['rmse'] < 0.05
    return run


def test_a_users_pd_node_is_swapped_in_under_lockstep_and_its_silence_ends_the_run(
        procs, tmp_path):
    bag = tmp_path / 'pd'
    # paced at twice real time: a run until stopped that raced would keep both cores busy for
    # the seconds pd takes to start and be swapped in
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0', '-p', 'mode:=lockstep',
                      '-p', 'real_time_factor:=2.0', '-p', 'peer_timeout:=3.0',
                      '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        pd = swap_in_pd(procs, watcher, sim, 1500)
    pd.send_signal(signal.SIGKILL)  # the barrier waited for pd; now its peer timeout ends it
    assert procs.wait(sim, timeout=60) == 1
    assert 'pd has not answered step' in procs.output(sim)
    run = check_pd_took_over(bag)
    # lockstep: every step after the swap has pd's command for its own stamp
    commands = run.commands['pd']
    assert np.all(np.isin(run.time[run.time >= run.switches[1][0]], commands.time))


def test_a_users_pd_node_is_swapped_in_under_realtime(procs, tmp_path):
    bag = tmp_path / 'pd_realtime'
    # paced at half real time: each step has 2 ms of wall time, so that a loaded host (the
    # suite's other worker) does not make most commands late and the PD loop ring
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0', '-p', 'mode:=realtime',
                      '-p', 'real_time_factor:=0.5', '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        swap_in_pd(procs, watcher, sim, 1500)
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=60) == 0, procs.output(sim)
    check_pd_took_over(bag, realtime=True)


def test_the_pd_node_takes_sigint_back_when_started_with_it_ignored(procs):
    import signal as signals
    import sys
    # a background job of a script starts with SIGINT ignored: the module takes it back
    # before its imports, so that a kill -INT during them is not lost
    ignored = lambda: signals.signal(signals.SIGINT, signals.SIG_IGN)  # noqa: E731
    check = subprocess.run(
        [sys.executable, '-c', 'import signal; import smc_control.examples.pd_controller; '
         'print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)'],
        capture_output=True, text=True, preexec_fn=ignored, timeout=60)
    assert check.stdout.strip() == 'True', check.stderr
    pd = procs.start('pd_controller', preexec_fn=ignored)
    with Watcher(procs.domain) as watcher:
        watcher.spin_until(lambda: watcher.node.count_publishers('/pd/commands') > 0, pd,
                           what='the pd publisher')
    # at once: under load the node was at times still building its subscriptions, and a
    # KeyboardInterrupt there ended it by SIGINT (-2) instead of exit 0
    pd.send_signal(signal.SIGINT)
    assert procs.wait(pd, timeout=20) == 0, procs.output(pd)
