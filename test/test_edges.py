"""Bad input at the offline edges: command lines, params files, output paths, bags on disk."""

import os
import resource
import shutil
import subprocess
import sys

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from smc_control import config, safe_yaml
from smc_control.bag import contract
from smc_control.bag.reader import read_run
from smc_control.bag.writer import BagWriter, write_result
from smc_control.loop import single
from smc_control.nodes.supervisor import LatencyHistogram

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cli(*args, **kwargs):
    return subprocess.run([sys.executable, '-m', 'smc_control.cli', *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=600, **kwargs)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Record a short, valid arm run."""
    path = tmp_path_factory.mktemp('bags') / 'smc'
    write_result(single.simulate(config.build('arm', 'smc'), duration=1.0), str(path))
    return path


def files_under(path):
    """Return every file below ``path`` with its bytes (to check that nothing changed)."""
    found = {}
    for folder, _, names in os.walk(path):
        for name in names:
            with open(os.path.join(folder, name), 'rb') as handle:
                found[os.path.join(folder, name)] = handle.read()
    return found


def bomb(tmp_path):
    lines = ['a: &a [x, x, x, x, x, x, x, x, x]']
    for previous, name in zip('abcdefgh', 'bcdefghi'):
        lines.append(f'{name}: &{name} [' + ', '.join([f'*{previous}'] * 9) + ']')
    path = tmp_path / 'bomb.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return path


def shaped_bag(path, names, position, velocity=None, extra=()):
    """Write a bag of 50 JointStates (and references) with these names and values."""
    velocity = position if velocity is None else velocity
    with BagWriter(str(path)) as out:
        for k in range(50):
            t_ns = k * 1_000_000
            out.write(contract.JOINT_STATES, t_ns,
                      contract.joint_state(t_ns, names, position, velocity, []))
            out.write(contract.REFERENCE, t_ns,
                      contract.trajectory(t_ns, ['joint1', 'joint2'], [0.0, 0.0], [0.0, 0.0],
                                          [0.0, 0.0]))
        for topic, message in extra:
            out.write(topic, 0, message)
    return str(path)


CASES = {
    'zero duration': (['simulate', '--duration', '0'], 'at least one control period'),
    'duration under a period': (['simulate', '--duration', '0.0004'],
                                'at least one control period'),
    'duration too long for memory': (['simulate', '--duration', '1e6'], 'GiB of memory'),
    'absurd duration': (['simulate', '--duration', '1e6'], 'GiB of memory'),
    'NaN duration': (['simulate', '--duration', 'nan'], 'nan is not a finite number'),
    'params not UTF-8': (['simulate', '--params', '{latin1}'], 'is not UTF-8 text'),
    'params alias bomb': (['simulate', '--params', '{bomb}'], 'expands to more than'),
    'params not YAML': (['simulate', '--params', '{broken}'], 'is not valid YAML'),
    'params of the wrong shape': (['simulate', '--params', '{listed}'],
                                  'ros__parameters must map names to values'),
    'controller that is a list': (['simulate', '--set', 'controller=[1, 2]'],
                                  'unknown controller [1, 2]'),
    'huge value echoed': (['simulate', '--set', 'smc.k=' + 'x' * 100000], 'characters)'),
    'bag on /proc': (['simulate', '--bag', '/proc/smc_control_bag'], 'cannot write'),
    'bag under a file': (['simulate', '--bag', '{existing_file}/bag'], 'is not a directory'),
    'bag that exists': (['simulate', '--bag', '{existing_dir}'], 'exists already'),
    'json onto a file': (['analyze', '{bag}', '--json', '{existing_file}'], 'exists already'),
    'json onto a directory': (['analyze', '{bag}', '--json', '{existing_dir}'],
                              'a directory of that name exists'),
    'json under a file': (['analyze', '{bag}', '--json', '{existing_file}/r.json'],
                          'is not a directory'),
    'csv onto a file': (['analyze', '{bag}', '--csv', '{existing_file}'], 'exists already'),
    'plots onto a file': (['analyze', '{bag}', '--plots', '{existing_file}'],
                          'a file of that name exists'),
    'plots onto a directory': (['analyze', '{bag}', '--plots', '{existing_dir}'],
                               'exists already'),
    'window inverted': (['analyze', '{bag}', '--from', '2', '--to', '1'], 'is after'),
    'compare plots onto a file': (['compare', '{bag}', '--plots', '{existing_file}'],
                                  'a file of that name exists'),
    'reproduce into an existing directory': (['reproduce', '--out', '{existing_dir}'],
                                             'exists already'),
    'tune over a file': (['tune', '--controller', 'smc', '--budget', '1', '--out',
                          '{existing_file}'], 'exists already'),
    'robustness json over a file': (['robustness', '--controller', 'smc', '--samples', '2',
                                     '--json', '{existing_file}'], 'exists already'),
    'robustness plots onto a file': (['robustness', '--controller', 'smc', '--samples', '2',
                                      '--plots', '{existing_file}'], 'a file of that name'),
    'states shorter than their names': (['analyze', '{short_arrays}'], '1 position values'),
    'no joint names': (['analyze', '{no_names}'], 'no joint names'),
    'repeated joint names': (['analyze', '{repeated_names}'], 'repeated joint names'),
    'all-NaN positions': (['analyze', '{nan_positions}'], 'position not finite'),
    'active controller of the wrong type': (['analyze', '{wrong_active}'],
                                            'expected std_msgs/msg/String'),
    'run config with wrong types': (['analyze', '{wrong_config}'],
                                    'is not a valid configuration'),
    'run config of no system': (['analyze', '{no_system}'], 'names no known system'),
    'run config of an unknown loop': (['analyze', '{unknown_loop}'], 'names loop'),
    'recover onto an existing bag': (['recover', '{bag}', '--out', '{existing_dir}'],
                                     'exists already'),
    # every numeric flag: NaN, infinity, sign and range (issue 25)
    'tune weight nan': (['tune', '--controller', 'smc', '--w-peak', 'nan'],
                        'nan is not a finite number in [0, 1e+06]'),
    'analyze cutoff nan': (['analyze', '{bag}', '--cutoff', 'nan'], 'not a finite number in (0'),
    'analyze window inf': (['analyze', '{bag}', '--from', 'inf'], 'inf is not a finite number'),
    'simulate negative duration': (['simulate', '--duration', '-1'], 'not a finite number'),
    'simulate rate out of range': (['simulate', '--rate', '1e9'], 'not a finite number in [1,'),
    'negative seed': (['robustness', '--controller', 'smc', '--seed', '-1'],
                      '-1 is not in [0, 4294967295]'),
    'zero budget': (['tune', '--controller', 'smc', '--budget', '0'], '0 is not in [1,'),
    'fractional samples': (['robustness', '--controller', 'smc', '--samples', '1.5'],
                           "'1.5' is not an integer"),
    'spread of one': (['robustness', '--controller', 'smc', '--spread', '1'],
                      'not a finite number in [0, 0.99]'),
    'divergence bound zero': (['robustness', '--controller', 'smc', '--divergence-error', '0'],
                              'not a finite number in (0'),
    'sampling period nan': (['sampling', '--periods', 'nan', '1e-3'], 'not a finite number'),
}


@pytest.fixture(scope='module')
def places(tmp_path_factory, bag):
    tmp = tmp_path_factory.mktemp('edges')
    (tmp / 'latin1.yaml').write_bytes('/**:\n  ros__parameters:\n    rate: 1000.0 # \xe9\n'
                                      .encode('latin-1'))
    (tmp / 'broken.yaml').write_text('/**: {ros__parameters: [\n')
    (tmp / 'listed.yaml').write_text('/**:\n  ros__parameters: [1, 2]\n')
    (tmp / 'existing').mkdir()
    (tmp / 'existing' / 'keep.txt').write_text('keep me')
    (tmp / 'existing.json').write_text('{"keep": true}')
    names = ['joint1', 'joint2']
    return {
        'tmp': str(tmp), 'bag': str(bag), 'latin1': str(tmp / 'latin1.yaml'),
        'bomb': str(bomb(tmp)), 'broken': str(tmp / 'broken.yaml'),
        'listed': str(tmp / 'listed.yaml'), 'existing_dir': str(tmp / 'existing'),
        'existing_file': str(tmp / 'existing.json'),
        'short_arrays': shaped_bag(tmp / 'short', names, [0.1]),
        'no_names': shaped_bag(tmp / 'nonames', [], []),
        'repeated_names': shaped_bag(tmp / 'repeated', ['joint1', 'joint1'], [0.1, 0.2]),
        'nan_positions': shaped_bag(tmp / 'nan', names, [np.nan, np.nan], [0.0, 0.0]),
        'wrong_active': shaped_bag(tmp / 'active', names, [0.1, 0.2], extra=[
            ('/arm_sim/active_controller', contract.float_array([1.0]))]),
        'wrong_config': shaped_bag(tmp / 'config', names, [0.1, 0.2], extra=[
            (contract.RUN_CONFIG, contract.string(
                'system: arm\nparams: {"/**": {ros__parameters: {rate: fast}}}\n'))]),
        'no_system': shaped_bag(tmp / 'nosystem', names, [0.1, 0.2], extra=[
            (contract.RUN_CONFIG, contract.string('system: [1, 2]\n'))]),
        'unknown_loop': shaped_bag(tmp / 'loop', names, [0.1, 0.2], extra=[
            (contract.RUN_CONFIG, contract.string('system: arm\nloop: faster\n'))]),
    }


@pytest.mark.parametrize('case', sorted(CASES))
def test_bad_input_is_one_line_exit_2_and_nothing_overwritten(case, places):
    args, expected = CASES[case]
    args = [arg.format(**places) for arg in args]
    before = files_under(places['tmp'])
    done = cli(*args)
    assert done.returncode == 2, done.stdout + done.stderr
    assert 'Traceback' not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) < 700, done.stderr[:2000]
    assert expected in done.stderr, done.stderr
    assert files_under(places['tmp']) == before  # nothing written, changed or left behind


def test_missing_parent_directories_are_created_as_ros2_bag_record_does(tmp_path):
    # issue 24: in a fresh clone the README's first command ended "directory ... does not exist"
    bag = tmp_path / 'runs' / 'new' / 'bag'
    done = cli('simulate', '--duration', '0.01', '--quiet', '--bag', str(bag))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'runs' / 'new' / 'bag' / 'metadata.yaml').is_file()
    done = cli('analyze', str(tmp_path / 'runs' / 'new' / 'bag'), '--json',
               str(tmp_path / 'out' / 'deeper' / 'r.json'))
    assert done.returncode == 0 and (tmp_path / 'out' / 'deeper' / 'r.json').is_file()


def test_every_float_literal_a_user_types_is_a_number():
    # YAML 1.1 reads 1e5 as a string: --set rate=1e5 was "must be a number"
    for literal in ('1e5', '1.0e5', '1E5'):
        assert config.parse_overrides([f'rate={literal}'])['rate'] == 100000.0
    done = cli('simulate', '--set', 'rate=1e4', '--duration', '0.001', '--quiet')
    assert done.returncode == 0 and '10 steps at 10000 Hz' in done.stdout, done.stderr


def test_force_replaces_an_output_whole(bag, tmp_path):
    target = tmp_path / 'r.json'
    target.write_text('old')
    done = cli('analyze', str(bag), '--json', str(target), '--force')
    assert done.returncode == 0, done.stderr
    assert target.read_text().startswith('{') and '"schema"' in target.read_text()
    assert sorted(os.listdir(tmp_path)) == ['r.json']  # no temporary left beside it
    plots = tmp_path / 'plots'
    plots.mkdir()
    (plots / 'stale.png').write_text('old figure')
    done = cli('analyze', str(bag), '--plots', str(plots), '--force')
    assert done.returncode == 0, done.stderr
    assert 'stale.png' not in os.listdir(plots) and 'position_joint1.png' in os.listdir(plots)


def test_yaml_alias_bomb_is_refused_quickly_with_a_short_message(tmp_path):
    with pytest.raises(safe_yaml.YamlError) as error:
        safe_yaml.load(bomb(tmp_path).read_bytes(), 'the bomb')
    assert 'expands to more than 100000 values' in str(error.value)
    with pytest.raises(safe_yaml.YamlError):
        safe_yaml.load('a: &a [*a]\n', 'a loop')  # refers to itself: endless
    assert safe_yaml.load('a: [1, 2]\n', 'fine') == {'a': [1, 2]}


def test_every_chunk_carries_a_crc(bag):
    mcap_file = bag / 'smc.mcap'
    with open(mcap_file, 'rb') as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if isinstance(r, Chunk)]
    assert chunks and all(chunk.uncompressed_crc != 0 for chunk in chunks)


def test_a_single_flipped_bit_in_a_position_is_caught(bag, tmp_path):
    copy = tmp_path / 'flipped'
    shutil.copytree(bag, copy)
    mcap_file = copy / 'smc.mcap'
    data = bytearray(mcap_file.read_bytes())
    run = read_run(str(bag))
    value = np.float64(run.position[500, 1]).tobytes()  # one joint position, mid-run
    at = data.find(value)
    assert at > 0 and data.count(value) == 1
    data[at] ^= 0x01  # the lowest mantissa bit: a plausible, wrong number
    mcap_file.write_bytes(bytes(data))
    done = cli('analyze', str(copy))
    assert done.returncode == 2 and 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and 'checksum mismatch' in done.stderr
    with open(mcap_file, 'rb') as stream:  # an independent reader agrees
        with pytest.raises(CRCValidationError):
            for _ in StreamReader(stream, validate_crcs=True).records:
                pass


def test_a_write_that_fails_leaves_no_half_bag(tmp_path):
    bag = tmp_path / 'big'

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (200 * 1024, 200 * 1024))  # ulimit -f 200
    done = cli('simulate', '--quiet', '--duration', '10', '--bag', str(bag),
               preexec_fn=limit_file_size)
    assert done.returncode == 1, done.stdout + done.stderr
    assert 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and 'the partial bag was removed' \
        in done.stderr
    assert os.listdir(tmp_path) == []  # neither the bag nor its partial directory


def test_recover_keeps_every_intact_message_of_a_cut_bag(tmp_path):
    bag = tmp_path / 'whole'
    write_result(single.simulate(config.build('arm', 'smc'), duration=5.0), str(bag))
    original = bag / 'whole.mcap'
    partial = tmp_path / 'cut.partial'
    partial.mkdir()
    data = original.read_bytes()
    with open(original, 'rb') as stream:
        records = StreamReader(stream, emit_chunks=True).records
        chunk_ends = []
        for record in records:
            if isinstance(record, Chunk):
                chunk_ends.append(stream.tell())
    cut = chunk_ends[1] + 1000  # two whole chunks and part of the next record
    (partial / 'cut.mcap').write_bytes(data[:cut])
    with pytest.raises(McapError):
        make_reader(open(partial / 'cut.mcap', 'rb')).get_summary()
    done = cli('recover', str(partial))
    assert done.returncode == 0, done.stderr
    assert 'recovered' in done.stdout and 'cut short' in done.stdout
    recovered = tmp_path / 'cut'
    assert (recovered / 'metadata.yaml').exists() and partial.exists()  # source untouched
    with open(recovered / 'cut.mcap', 'rb') as stream:
        kept = [(channel.topic, message.log_time, message.data) for _, channel, message in
                make_reader(stream, decoder_factories=[DecoderFactory()]).iter_messages(
                    log_time_order=False)]
    with Reader(bag) as reader:
        everything = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
    assert 0 < len(kept) < len(everything)
    assert set(kept) <= set(everything)  # nothing invented, nothing changed
    assert cli('analyze', str(recovered)).returncode == 0


def test_latency_statistics_take_fixed_memory_and_keep_their_quantiles():
    histogram = LatencyHistogram()
    size = histogram.bins.nbytes
    samples = np.random.default_rng(0).lognormal(-8.0, 1.0, 50_000)
    for value in samples:
        histogram.add(float(value))
    assert histogram.bins.nbytes == size and histogram.count == samples.size
    for q in (0.5, 0.9, 0.99):
        assert histogram.quantile(q) == pytest.approx(np.quantile(samples, q), rel=2e-3)
    assert histogram.maximum == samples.max()
