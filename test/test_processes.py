"""Commands that start processes bound them by the machine, and end them on SIGINT and SIGTERM."""

import os
import signal
import subprocess
import time

import pytest
from ros_helpers import BIN
from smc_control.cli import main
from smc_control.cli.preflight import process_limit


def children(pid):
    try:
        with open(f'/proc/{pid}/task/{pid}/children') as handle:
            return [int(p) for p in handle.read().split()]
    except OSError:
        return []


def alive(pid):
    try:
        with open(f'/proc/{pid}/stat') as handle:
            return handle.read().split(') ')[1][0] != 'Z'
    except OSError:
        return False


@pytest.mark.parametrize('argv', [
    ['reproduce', '--jobs', '100000'],
    ['reproduce', '--jobs', '0'],
    ['robustness', '--controller', 'smc', '--samples', '10', '--workers', '100000'],
])
def test_process_counts_beyond_the_machine_are_refused_in_one_line(argv, tmp_path, capsys):
    assert main(argv + (['--out', str(tmp_path / 'r')] if argv[0] == 'reproduce' else [])) == 2
    err = capsys.readouterr().err.strip()
    assert f'must be in [1, {process_limit()}] on this machine' in err
    assert len(err.splitlines()) == 1 and not (tmp_path / 'r').exists()


@pytest.mark.parametrize('duration, message', [
    ('1e-9', '--duration must be in [0.1, 3600] s'), ('0', '--duration must be in [0.1, 3600]'),
    ('-1', '--duration must be in [0.1, 3600] s'), ('nan', 'nan is not a finite number')])
def test_a_reproduction_too_short_to_measure_is_refused(duration, message, tmp_path, capsys):
    assert main(['reproduce', '--out', str(tmp_path / 'r'), '--duration', duration]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / 'r').exists()


@pytest.mark.parametrize('signum, code', [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stopped_reproduction_ends_its_workers_and_leaves_nothing(signum, code, tmp_path):
    run = subprocess.Popen([f'{BIN}/smc_control', 'reproduce', '--out', str(tmp_path / 'r'),
                            '--jobs', '2', '--duration', '5'],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(children(run.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)  # the workers exist and are at work
    workers = children(run.pid)
    assert len(workers) >= 2, run.stderr.read() if run.poll() is not None else workers
    time.sleep(1.0)  # well inside the first scenarios
    run.send_signal(signum)
    out, err = run.communicate(timeout=60)
    assert run.returncode == code, err
    assert 'Traceback' not in err and err.strip().splitlines()[-1].endswith(
        'terminated' if signum == signal.SIGTERM else 'interrupted'), err
    assert not [pid for pid in workers if alive(pid)]
    assert os.listdir(tmp_path) == []  # no output, no temporary directory
