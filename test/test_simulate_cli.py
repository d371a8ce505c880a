"""The ``smc_control simulate`` command, its configuration and the bags it writes."""

import os
import subprocess
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from smc_control import config
from smc_control.cli import main
from smc_control.systems import SYSTEMS
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def simulate(*args):
    return subprocess.run([sys.executable, '-m', 'smc_control.cli', 'simulate', '--quiet',
                           *args], capture_output=True, text=True, cwd=ROOT)


def test_bag_follows_the_contract(tmp_path):
    bag = tmp_path / 'run'
    done = simulate('--system', 'arm', '--controller', 'smc', '--duration', '0.5',
                    '--bag', str(bag))
    assert done.returncode == 0, done.stderr
    assert 'joint1' in done.stdout and 'RMS error' in done.stdout
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics['/joint_states'] == 'sensor_msgs/msg/JointState'
        assert topics['/reference'] == 'trajectory_msgs/msg/JointTrajectory'
        assert topics['/smc/commands'] == 'std_msgs/msg/Float64MultiArray'
        assert topics['/smc/state'] == 'std_msgs/msg/Float64MultiArray'
        assert topics['/clock'] == 'rosgraph_msgs/msg/Clock'
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts['/joint_states'] == counts['/smc/commands'] == 500
        assert counts['/clock'] == 50  # ticked at clock_rate, 100 Hz of sim time
        first = {}
        for connection, timestamp, data in reader.messages():
            first.setdefault(connection.topic, (timestamp,
                                                typestore.deserialize_cdr(data,
                                                                          connection.msgtype)))
    stamp, state = first['/joint_states']
    assert stamp == 0 and list(state.name) == ['joint1', 'joint2']
    ref = first['/reference'][1]
    assert list(ref.joint_names) == ['joint1', 'joint2']
    assert np.allclose(ref.points[0].positions, [0.0, 1.0])
    labels = [d.label for d in first['/smc/state'][1].layout.dim]
    assert labels == ['s1', 's2']
    assert np.allclose(first['/smc/commands'][1].data, state.effort)


def test_independent_mcap_reader_sees_the_same_messages(tmp_path):
    bag = tmp_path / 'run'
    assert simulate('--system', 'pendulum', '--duration', '0.2', '--bag',
                    str(bag)).returncode == 0
    mcap_file = next(bag.glob('*.mcap'))
    positions = []
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=['/joint_states']):
            assert schema.name == 'sensor_msgs/msg/JointState'
            positions.append(decoded.position[0])
            assert decoded.header.stamp.sec * 10 ** 9 + decoded.header.stamp.nanosec \
                == message.log_time
    assert len(positions) == 200
    assert positions[0] == pytest.approx(-np.pi / 60)


@pytest.mark.parametrize('system', ['arm', 'cartpole'])
def test_an_offline_bag_carries_the_robot_and_its_link_frames(tmp_path, system):
    """As the plant node gives them: /robot_description once, /tf at every state."""
    from smc_control.models.link_frames import LinkFrames
    bag = tmp_path / 'run'
    assert simulate('--system', system, '--duration', '0.2', '--bag',
                    str(bag)).returncode == 0
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        decoded = [(channel.topic, message.log_time, ros) for _, channel, message, ros in
                   make_reader(stream, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages(topics=['/tf', '/joint_states',
                                                  '/robot_description'])]
    descriptions = [ros.data for topic, _, ros in decoded if topic == '/robot_description']
    assert len(descriptions) == 1 and descriptions[0].startswith('<?xml')
    states = {t: ros for topic, t, ros in decoded if topic == '/joint_states'}
    transforms = {t: ros for topic, t, ros in decoded if topic == '/tf'}
    assert len(states) == 200 and transforms.keys() == states.keys()
    frames = LinkFrames(descriptions[0], list(states[0].name))
    for t, message in transforms.items():
        got = [[x.transform.translation.x, x.transform.translation.y,
                x.transform.translation.z, x.transform.rotation.x, x.transform.rotation.y,
                x.transform.rotation.z, x.transform.rotation.w] for x in message.transforms]
        assert all(x.header.stamp.sec * 10 ** 9 + x.header.stamp.nanosec == t
                   for x in message.transforms)
        np.testing.assert_allclose(got, frames.transforms(list(states[t].position)), atol=1e-12)


def test_existing_bag_is_not_overwritten(tmp_path):
    bag = tmp_path / 'run'
    bag.mkdir()
    (bag / 'keep.txt').write_text('precious')
    done = simulate('--duration', '0.1', '--bag', str(bag))
    assert done.returncode == 2
    assert 'exists already' in done.stderr and 'Traceback' not in done.stderr
    assert (bag / 'keep.txt').read_text() == 'precious'
    assert sorted(os.listdir(bag)) == ['keep.txt']


@pytest.mark.parametrize('setting, message', [
    ('smc.kk=1', "unknown smc parameter 'kk'; valid: boundary_layer, k, lambda"),
    ('bogus=1', "unknown run parameter 'bogus'; valid:"),
    ('nothing.k=1', "unknown key 'nothing.k'; valid keys: controller, rate"),
    ('smc.k=-1', 'k must be >= 0'),
    ('smc.k=[1,2,3]', 'k needs 2 values, got 3'),
    ('plant.friction=maybe', 'friction must be true or false'),
    ('smc.switching=bang', 'switching must be one of sign, saturation'),
    ('plant.m1=0', 'm1 must be >= 1e-06'),
    ('nokey', 'expects key=value'),
])
def test_bad_set_is_one_line_error_with_exit_2(capsys, setting, message):
    assert main(['simulate', '--quiet', '--duration', '0.01', '--set', setting]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_set_reaches_plant_trajectory_controller_and_initial_state():
    cfg = config.build('arm', 'smc', overrides=config.parse_overrides([
        'plant.m2=2.5', 'reference.omega=[1.0,2.0]', 'smc.lambda=[3,4]',
        'initial_state=[0.1,0.2,0,0]', 'substeps=4']))
    assert cfg.plant['m2'] == 2.5
    assert cfg.reference['omega'] == (1.0, 2.0)
    assert cfg.build_controller().params['lambda'] == (3.0, 4.0)
    assert cfg.run['initial_state'] == (0.1, 0.2, 0.0, 0.0) and cfg.run['substeps'] == 4


def test_params_file_round_trip(tmp_path):
    cfg = config.build('arm', 'rbf_smc', overrides={'rbf_smc.gamma': 42.0, 'rate': 500.0})
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(cfg.as_params_file()))
    again = config.build('arm', params_files=[str(path)])
    assert again.controller == 'rbf_smc'
    assert again.plant == cfg.plant and again.reference == cfg.reference
    assert again.run == cfg.run and again.controllers['rbf_smc'] == {'gamma': 42.0}


@pytest.mark.parametrize('system', sorted(SYSTEMS))
def test_shipped_config_declares_every_parameter(system):
    path = os.path.join(ROOT, 'config', f'{system}.yaml')
    cfg = config.build(system, params_files=[path])
    declared = set(config.valid_keys(cfg.system))
    assert set(config.read_params_file(path, cfg.system)) == declared


@pytest.mark.parametrize('system', sorted(SYSTEMS))
def test_shipped_config_is_what_params_generates(system, tmp_path, capsys):
    """`make config` (smc_control params) writes config/*.yaml: the files are its output."""
    with open(os.path.join(ROOT, 'config', f'{system}.yaml')) as stream:
        shipped = stream.read()
    assert main(['params', '--system', system]) == 0
    assert capsys.readouterr().out == shipped
    out = tmp_path / f'{system}.yaml'
    assert main(['params', '--system', system, '--out', str(out)]) == 0
    assert out.read_text() == shipped
    assert main(['params', '--system', system, '--out', str(out)]) == 2  # never overwritten
    assert 'exists already' in capsys.readouterr().err


@pytest.mark.parametrize('system', sorted(SYSTEMS))
def test_shipped_config_holds_the_defaults(system):
    path = os.path.join(ROOT, 'config', f'{system}.yaml')
    with open(path) as stream:
        shipped = yaml.safe_load(stream)
    assert shipped == config.default_document(config.get_system(system))


def test_params_file_errors_are_clear(tmp_path):
    broken = tmp_path / 'broken.yaml'
    broken.write_text('arm_sim: [unclosed')
    assert main(['simulate', '--params', str(broken)]) == 2
    missing = tmp_path / 'missing.yaml'
    assert main(['simulate', '--params', str(missing)]) == 2


def test_diverging_run_is_reported_with_exit_1(capsys):
    # no gravity compensation and a huge initial speed: the state leaves the bounds
    code = main(['simulate', '--quiet', '--controller', 'none', '--duration', '2',
                 '--set', 'initial_state=[0,0,1000,0]', '--set', 'state_limit=100'])
    assert code == 1
    assert 'left |x| <= 100' in capsys.readouterr().err


def test_non_physical_p_vector_is_rejected(capsys):
    assert main(['simulate', '--set', 'plant.model=p_vector', '--set',
                 'plant.p=[1,1,2,1,1]']) == 2
    assert 'positive definite' in capsys.readouterr().err


def test_progress_gives_rate_and_time_left():
    from smc_control.progress import Progress
    progress = Progress('simulating', total=10000, unit='steps')
    # the first line may follow a start-up (a compile): no rate, no time left yet
    assert progress.line(0.25, 2.0) == 'simulating:  25.0% in 2.0 s'
    assert progress.line(0.5, 3.0) == 'simulating:  50.0% in 3.0 s, 2.0 s left (2,500 steps/s)'
    assert progress.line(1.0, 8.0) == 'simulating: 100.0% in 8.0 s (1,250 steps/s)'
    clock = Progress('x')
    assert clock.line(0.5, 1.0) == 'x:  50.0% in 1.0 s'
    assert clock.line(0.75, 1.5) == 'x:  75.0% in 1.5 s, 0.5 s left'
    assert Progress('y').line(1.0, 2.0) == 'y: 100.0% in 2.0 s'


def test_version_help_defaults_and_key_table(capsys):
    import re
    from smc_control.cli import main
    assert main(['--version']) == 0
    package_xml = open(os.path.join(os.path.dirname(__file__), '..', 'package.xml')).read()
    version = re.search(r'<version>([^<]+)</version>', package_xml).group(1)
    assert capsys.readouterr().out.strip() == f'smc_control {version}'
    assert main(['robustness', '--help']) == 0
    help_text = capsys.readouterr().out
    for default in ('(default: 200)', '(default: 0.2)', '(default: arm)', '(default: 0)'):
        assert default in help_text
    assert main(['simulate', '--system', 'arm', '--list-keys']) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split() == ['key', 'type', 'default', 'admissible', 'description']
    rows = {line.split()[0]: line for line in table[1:]}
    assert set(rows) == set(config.valid_keys(config.get_system('arm')))
    assert re.search(r'^smc\.lambda +float_list +\[10\.0, 10\.0\] +\[0, inf\] each, 2 values '
                     r'+sliding surface slope', rows['smc.lambda'])
    assert re.search(r'^rbf_smc\.network +str +.shared. +shared \| per_joint, read-only on ROS',
                     rows['rbf_smc.network'])
