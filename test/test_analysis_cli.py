"""``smc_control analyze`` and ``compare`` on real bags, and their failure modes."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from smc_control import config
from smc_control.bag import contract
from smc_control.bag.reader import read_run
from smc_control.bag.writer import BagWriter
from smc_control.cli import main
from smc_control.systems import SYSTEMS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    base = tmp_path_factory.mktemp('bags')
    out = {}
    for controller in ('smc', 'rbf_smc'):
        path = base / controller
        assert main(['simulate', '--quiet', '--controller', controller, '--duration', '3',
                     '--bag', str(path)]) == 0
        out[controller] = path
    return out


def cli(*args):
    return subprocess.run([sys.executable, '-m', 'smc_control.cli', *args], cwd=ROOT,
                          capture_output=True, text=True)


def test_analyze_prints_tables_and_writes_json_csv_plots(bags, tmp_path):
    done = cli('analyze', str(bags['rbf_smc']), '--json', str(tmp_path / 'r.json'),
               '--csv', str(tmp_path / 'r.csv'), '--plots', str(tmp_path / 'plots'))
    assert done.returncode == 0, done.stderr
    for word in ('segment rbf_smc', 'rmse', 'delay_time', 'chattering', 'approximation of f'):
        assert word in done.stdout
    report = json.loads((tmp_path / 'r.json').read_text())
    assert report['schema'] == 6 and report['system'] == 'arm'
    assert report['evaluation'] == 'sampled'
    segment = report['segments'][0]
    # link 2 starts at rest 1 rad off cos(0): its step figures are left out, and why is said
    link2 = segment['joints']['joint2']['response']['actual']
    assert link2['overshoot_pct'] is None and 'not where the reference starts' in link2[
        'undefined']['overshoot_pct']
    assert 'joint2 actual delay_time, joint2 actual rise_time' in done.stdout
    assert segment['joints']['joint2']['response']['desired']['extremum'] == 'trough'
    assert segment['holes'] == {'steps': 3000, 'complete': True, 'missing': {
        '/joint_states': 0, '/reference': 0, '/rbf_smc/commands': 0}}
    assert 'lacks steps' not in done.stdout
    assert set(segment['joints']) == {'joint1', 'joint2'}
    # f against f_hat, recomputed here from the bag's states and the true plant
    from smc_control.controllers.arm_rbf_smc import ideal_output
    from smc_control.trajectories import ReferencePoint
    run = read_run(str(bags['rbf_smc']))
    cfg = config.build('arm', 'rbf_smc', documents=[run.run_config['params']])
    x = np.hstack((run.position, run.velocity))
    f = ideal_output(cfg.system.build_model(cfg.plant), x, ReferencePoint(
        run.ref_position, run.ref_velocity, run.ref_acceleration),
        np.array(cfg.controllers.get('rbf_smc', {}).get('lambda', (5.0, 5.0))))
    internals = run.states['rbf_smc']
    f_hat = internals.sample_at(run.time)[:, [internals.labels.index('f_hat1'),
                                              internals.labels.index('f_hat2')]]
    error = np.linalg.norm(f - f_hat, axis=1)
    approximation = segment['approximation']['f']
    assert approximation['rmse'] == pytest.approx(np.sqrt(np.nanmean(error ** 2)), rel=1e-9)
    assert 0 < approximation['rmse'] < approximation['reference_rms']
    rows = (tmp_path / 'r.csv').read_text().splitlines()
    assert rows[0] == 'segment,controller,item,group,metric,value'
    assert any(',joint1,tracking,rmse,' in row for row in rows)
    figures = sorted(os.listdir(tmp_path / 'plots'))
    for name in ('position_joint1.png', 'position_joint2.png', 'tracking_error.png',
                 'effort_u0.png', 'velocity_joint1.png', 'sliding_rbf_smc.png',
                 'approximation_rbf_smc.png'):
        assert name in figures


def test_analyze_numbers_match_the_simulation(bags):
    from smc_control import config
    from smc_control.analysis import metrics, report
    from smc_control.loop import single
    result = single.simulate(config.build('arm', 'smc'), duration=3.0)
    rmse = metrics.rmse(result.ref_position[:, 0] - result.position()[:, 0], result.time)
    analyzed = report.analyze(read_run(str(bags['smc'])))
    assert analyzed['segments'][0]['joints']['joint1']['tracking']['rmse'] == \
        pytest.approx(rmse, rel=1e-12)


def test_time_window(bags):
    run = read_run(str(bags['smc']), t_from=1.0, t_to=2.0)
    assert run.time[0] == pytest.approx(1.0) and run.time[-1] == pytest.approx(2.0)


def write_state(bag, run, k):
    """Write step ``k`` of ``run``'s states to ``bag``; return its stamp [ns]."""
    t_ns = int(round(run.time[k] * 1e9))
    bag.write(contract.JOINT_STATES, t_ns, contract.joint_state(
        t_ns, run.joint_names, run.position[k], run.velocity[k], run.effort[k]))
    return t_ns


def test_segments_split_at_switches(tmp_path, bags):
    # a recording with a switch: splice the smc run, then announce rbf_smc at t = 1.5 s
    run = read_run(str(bags['smc']))
    path = tmp_path / 'switched'
    with BagWriter(str(path)) as bag:
        for k in range(len(run.time)):
            t_ns = write_state(bag, run, k)
            bag.write(contract.REFERENCE, t_ns, contract.trajectory(
                t_ns, run.joint_names, run.ref_position[k], run.ref_velocity[k],
                run.ref_acceleration[k]))
        bag.write('/arm_sim/active_controller', 0, contract.string('smc'))
        bag.write('/arm_sim/active_controller', int(1.5e9), contract.string('rbf_smc'))
    done = cli('analyze', str(path))
    assert done.returncode == 0, done.stderr
    assert 'segment smc: t = 0.000 .. 1.499 s' in done.stdout
    assert 'segment rbf_smc: t = 1.500 .. 2.999 s' in done.stdout


def test_a_command_recorded_late_is_read_at_the_step_it_answers(tmp_path, bags):
    # a live recording writes a stamped answer that arrived a step late at the step it
    # answers, after the next step's messages: the bag's commands are out of log-time order,
    # and the reader (rosbags, which merges by log time) puts it back in place
    run = read_run(str(bags['smc']))
    commands = run.commands['smc']
    order = list(range(len(commands.time)))
    order[10], order[11] = 11, 10
    path = tmp_path / 'late'
    with BagWriter(str(path)) as bag:
        for k in range(len(run.time)):
            write_state(bag, run, k)
        for k in order:
            bag.write('/smc/commands', int(round(commands.time[k] * 1e9)),
                      contract.float_array(commands.values[k]))
    late = read_run(str(path), require_reference=False).commands['smc']
    assert np.array_equal(late.time, commands.time)
    assert np.array_equal(late.values, commands.values)


def test_steps_missing_from_a_bag_are_counted_per_topic_and_said(tmp_path, bags):
    # a recording that lost states and commands in transit (a realtime recorder under load)
    import yaml
    from smc_control.analysis import report
    run = read_run(str(bags['smc']))
    path = tmp_path / 'holes'
    lost_states, lost_commands = set(range(100, 140)), set(range(500, 655))
    with BagWriter(str(path)) as bag:
        bag.write(contract.RUN_CONFIG, 0, contract.string(yaml.safe_dump(run.run_config)))
        commands = run.commands['smc']
        for k, t in enumerate(run.time):
            t_ns = int(round(t * 1e9))
            if k not in lost_states:
                write_state(bag, run, k)
            bag.write(contract.REFERENCE, t_ns, contract.trajectory(
                t_ns, run.joint_names, run.ref_position[k], run.ref_velocity[k],
                run.ref_acceleration[k]))
            if k not in lost_commands:
                bag.write('/smc/commands', t_ns, contract.float_array(commands.values[k]))
    analyzed = report.analyze(read_run(str(path)))
    holes = analyzed['segments'][0]['holes']
    assert holes == {'steps': 3000, 'complete': False, 'missing': {
        '/joint_states': 40, '/reference': 0, '/smc/commands': 155}}
    text = report.format_text(analyzed)
    assert 'WARNING: the bag lacks steps of this segment (3000 steps): /joint_states 40, ' \
        '/smc/commands 155; its metrics were computed over the holes' in text
    rows = report.flat_rows(analyzed)
    assert {'segment': 0, 'controller': 'smc', 'item': '/smc/commands', 'group': 'holes',
            'metric': 'missing_steps', 'value': 155} in rows


def test_compare_markdown_csv_json(bags, tmp_path):
    done = cli('compare', str(bags['smc']), str(bags['rbf_smc']), '--plots',
               str(tmp_path / 'cmp'))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == '| metric | smc (smc) | rbf_smc (rbf_smc) |'
    assert any(line.startswith('| joint1 RMSE [rad] |') for line in lines)
    assert any(line.startswith('| u0 chattering [N m/s] |') for line in lines)
    assert (tmp_path / 'cmp' / 'compare_joint1.png').exists()
    as_json = json.loads(cli('compare', str(bags['smc']), str(bags['rbf_smc']), '--format',
                             'json').stdout)
    assert len(as_json['metrics']['joint1 RMSE']) == 2
    as_csv = cli('compare', str(bags['smc']), '--format', 'csv').stdout.splitlines()
    assert as_csv[0] == 'metric,smc (smc)'


def test_joint_names_in_another_order_give_the_same_result(bags, tmp_path):
    run = read_run(str(bags['smc']))
    path = tmp_path / 'reordered'
    flip = [1, 0]
    names = [run.joint_names[i] for i in flip]
    with BagWriter(str(path)) as bag:
        bag.write(contract.RUN_CONFIG, 0, contract.string('system: arm\n'))
        for k, t in enumerate(run.time):
            t_ns = int(round(t * 1e9))
            bag.write(contract.JOINT_STATES, t_ns, contract.joint_state(
                t_ns, names, run.position[k, flip], run.velocity[k, flip], run.effort[k, flip]))
            bag.write(contract.REFERENCE, t_ns, contract.trajectory(
                t_ns, run.joint_names, run.ref_position[k], run.ref_velocity[k],
                run.ref_acceleration[k]))
    again = read_run(str(path))
    assert again.joint_names == ('joint1', 'joint2')
    assert np.array_equal(again.position, run.position)
    assert np.array_equal(again.effort, run.effort)


def expect_one_line_error(args, text):
    done = cli(*args)
    assert done.returncode == 2, done.stdout + done.stderr
    assert 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert text in done.stderr, done.stderr


def test_missing_path(tmp_path):
    expect_one_line_error(['analyze', str(tmp_path / 'nope')], 'no such bag')


def test_directory_that_is_not_a_bag(tmp_path):
    expect_one_line_error(['analyze', str(tmp_path)], 'is not a rosbag2 bag')


def test_truncated_mcap(bags, tmp_path):
    copy = tmp_path / 'truncated'
    shutil.copytree(bags['smc'], copy)
    mcap = next(copy.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    expect_one_line_error(['analyze', str(copy)], 'cannot')


def test_corrupted_mcap(bags, tmp_path):
    copy = tmp_path / 'corrupted'
    shutil.copytree(bags['smc'], copy)
    mcap = next(copy.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    rng = np.random.default_rng(0)
    start = len(data) // 3
    data[start:start + 4096] = rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()
    mcap.write_bytes(bytes(data))
    expect_one_line_error(['analyze', str(copy)], 'cannot')


def test_empty_bag(tmp_path):
    path = tmp_path / 'empty'
    BagWriter(str(path)).close()
    expect_one_line_error(['analyze', str(path)], 'has no /joint_states messages')


def test_bag_without_the_needed_topics(tmp_path):
    path = tmp_path / 'clock_only'
    with BagWriter(str(path)) as bag:
        for k in range(10):
            bag.write(contract.CLOCK, k * 1000000, contract.clock(k * 1000000))
    expect_one_line_error(['analyze', str(path)], 'has no /joint_states messages')


def test_bag_without_reference(bags, tmp_path):
    run = read_run(str(bags['smc']))
    path = tmp_path / 'no_reference'
    with BagWriter(str(path)) as bag:
        for k in range(5):
            bag.write(contract.JOINT_STATES, k, contract.joint_state(
                k, run.joint_names, run.position[k], run.velocity[k], run.effort[k]))
    expect_one_line_error(['analyze', str(path)], 'has no /reference messages')


def test_text_tables_and_figures_carry_units(tmp_path):
    from smc_control.analysis.plots import _estimate_label, PLAIN_TICKS
    from smc_control.analysis.report import analyze, format_text
    from smc_control.bag.reader import read_run
    from smc_control.bag.writer import write_result
    from smc_control.config import build
    from smc_control.loop.single import simulate
    bag = str(tmp_path / 'units')
    write_result(simulate(build('cartpole', 'smc'), duration=0.2), bag)
    text = format_text(analyze(read_run(bag)))
    for header in ('rmse [u]', 'ise [u^2 s]', 'itae [u s^2]', 'settling_time [s]',
                   'overshoot_pct [%]', 'chattering [u/s]', 'effort_energy [u^2 s]'):
        assert header in text
    assert 'cart (u = m)' in text and 'pole (u = rad)' in text and 'u0 (u = N)' in text
    assert PLAIN_TICKS(0.896536, None) == '0.896536' and PLAIN_TICKS(-100.0, None) == '-100'

    class Arm:
        system, descriptor = 'arm', SYSTEMS['arm']
    assert _estimate_label(Arm, 'joint1') == 'joint1: f, f_hat [N m]'  # a torque (3.60)
    assert _estimate_label(Arm, 'f') == 'f [rad/s^2]'  # the pendulum's: an acceleration (4.2)


@pytest.mark.parametrize('plots', [False, True])
def test_bags_of_different_systems_are_compared_each_with_its_own(tmp_path, plots, capsys):
    # issue 25: with --plots, an arm and a pendulum bag together ended in an IndexError
    for system in ('arm', 'pendulum'):
        assert main(['simulate', '--quiet', '--system', system, '--duration', '0.3',
                     '--bag', str(tmp_path / system)]) == 0
    capsys.readouterr()
    extra = ['--plots', str(tmp_path / 'plots')] if plots else []
    assert main(['compare', str(tmp_path / 'arm'), str(tmp_path / 'pendulum')] + extra) == 0
    table = capsys.readouterr().out
    assert '| joint1 RMSE [rad] |' in table and '| pole RMSE [rad] |' in table
    if plots:
        assert sorted(os.listdir(tmp_path / 'plots')) == [
            'compare_arm_effort_u0.png', 'compare_arm_effort_u1.png', 'compare_arm_joint1.png',
            'compare_arm_joint2.png', 'compare_pendulum_effort_u0.png',
            'compare_pendulum_pole.png']
