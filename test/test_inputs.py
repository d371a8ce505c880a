"""Every input path is a regular file before it is opened: a FIFO or a device never hangs."""

import os
import subprocess

import pytest
from ros_helpers import BIN, new_domain, ros_env


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / 'pipe'
    os.mkfifo(path)  # nobody writes: an open() for reading would block forever
    return str(path)


def run(argv, **kwargs):
    return subprocess.run(argv, capture_output=True, text=True, timeout=120, **kwargs)


@pytest.mark.parametrize('argv, what', [
    (['simulate', '--duration', '0.01', '--params', '{}'], 'params file'),
    (['simulate', '--system', 'urdf', '--duration', '0.01', '--set', 'plant.urdf={}'],
     'robot description'),
    (['simulate', '--controller', 'rbf_smc', '--duration', '0.01',
      '--set', 'rbf_smc.weights_file={}'], 'weights file'),
    (['analyze', '{}'], 'not a bag'),
    (['recover', '{}'], 'not a bag'),
])
def test_a_fifo_as_input_is_refused_in_one_line(fifo, argv, what):
    done = run([f'{BIN}/smc_control'] + [a.format(fifo) for a in argv])
    assert done.returncode == 2, done.stderr
    assert what in done.stderr and 'FIFO' in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_a_device_is_named_for_what_it_is():
    done = run([f'{BIN}/smc_control', 'recover', '/dev/zero'])
    assert done.returncode == 2
    assert done.stderr.strip() == 'smc_control recover: /dev/zero is a character device, ' \
        'not a bag'


def test_a_bag_directory_holding_a_fifo_is_refused(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    os.mkfifo(bag / 'bag_0.mcap')
    done = run([f'{BIN}/smc_control', 'analyze', str(bag)])
    assert done.returncode == 2 and 'is a FIFO (named pipe), not a regular file' in done.stderr


def test_arm_sim_refuses_a_fifo_params_file_before_rcl_reads_it(fifo):
    done = run([f'{BIN}/arm_sim', '--ros-args', '--params-file', fifo],
               env=ros_env(new_domain()))
    assert done.returncode == 2
    assert done.stderr.strip().endswith(f'params file {fifo} is a FIFO (named pipe), not a '
                                        'regular file'), done.stderr
