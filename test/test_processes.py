"""Commands that start processes bound them by the machine, and end them on SIGINT and SIGTERM."""

import os
import signal
import subprocess
import sys
import time

import pytest
from ros_helpers import BIN, new_domain, ros_env
from smc_control.cli import main
from smc_control.cli.preflight import process_limit


def children(pid):
    """Return the child processes of ``pid``, started from any of its threads."""
    found = []
    try:
        tasks = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return found
    for task in tasks:
        try:
            with open(f'/proc/{pid}/task/{task}/children') as handle:
                found += [int(p) for p in handle.read().split()]
        except OSError:
            continue
    return found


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


STUDY = ['robustness', '--controller', 'smc', '--samples', '20000', '--duration', '5',
         '--workers', '2', '--json', 'r.json']
#: command, and seconds between its first child process and the signal
STOPPED = {
    'reproduce': (['reproduce', '--out', 'r', '--jobs', '2', '--duration', '5'], 2.0),
    'local cluster': (STUDY, 2.0),
    # half-started, distributed can neither use nor close a cluster: the signal waits
    'local cluster starting': (STUDY, 0.0),
}


@pytest.mark.parametrize('command', sorted(STOPPED))
@pytest.mark.parametrize('signum, code', [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stopped_command_ends_its_processes_and_leaves_nothing(command, signum, code,
                                                                 tmp_path):
    argv, delay = STOPPED[command]
    run = subprocess.Popen([f'{BIN}/smc_control'] + argv, cwd=tmp_path,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(children(run.pid)) < (2 if delay else 1) and time.monotonic() < deadline:
        time.sleep(0.01)  # the workers exist
    time.sleep(delay)  # at work: well inside the first scenarios or chunks
    workers, queue = [], children(run.pid)
    while queue:  # and their children (a local cluster's nannies start the workers)
        workers.append(queue.pop())
        queue += children(workers[-1])
    assert len(workers) >= (2 if delay else 1), run.stderr.read() if run.poll() else workers
    run.send_signal(signum)
    out, err = run.communicate(timeout=60)
    assert run.returncode == code, err
    assert 'Traceback' not in err and err.strip().splitlines()[-1].endswith(
        'terminated' if signum == signal.SIGTERM else 'interrupted'), err
    deadline = time.monotonic() + 10  # an orphaned worker takes a moment to be reaped
    while [pid for pid in workers if alive(pid)] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in workers if alive(pid)]
    assert os.listdir(tmp_path) == []  # no output, no temporary directory


#: the controller executable's main in a child, with a look at the Fast DDS shared-memory
#: segments it maps as its real node is built (inside the parameter probe) and once it spins
ONE_PARTICIPANT = """
import os, signal, sys, threading, time
from smc_control.nodes import controller_node


def segments():
    with open('/proc/self/maps') as maps:
        return sorted({line.split()[-1] for line in maps if '/dev/shm/fastrtps_' in line})


seen = []
build = controller_node.ControllerNode


def spy(*args, **kwargs):
    seen.append(segments())
    return build(*args, **kwargs)


def look_then_stop():
    while len(seen) < 2:
        time.sleep(0.2)
        if len(seen) == 1:
            seen.append(segments())
    os.kill(os.getpid(), signal.SIGINT)


controller_node.ControllerNode = spy
threading.Thread(target=look_then_stop, daemon=True).start()
code = controller_node.main(sys.argv)
print(code, seen[0] == seen[1] and bool(seen[0]), seen, flush=True)
"""


@pytest.mark.ros
def test_a_node_process_makes_one_dds_participant():
    # the parameter probe's node used to go before the real node came: the participant went
    # with it (where Fast DDS deadlocked once in a few hundred starts) and was made again
    done = subprocess.run([sys.executable, '-c', ONE_PARTICIPANT, '--ros-args', '-r',
                           '__node:=computed_torque', '-p', 'system:=arm', '-p',
                           'type:=computed_torque'], env=ros_env(new_domain()),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[:2] == ['0', 'True'], done.stdout
    # and no second node of the real node's name lived beside it: the probe (which takes
    # that name, as launch's remapping gives it) coexisting with it took the name's rosout
    # publisher away when it went
    assert 'already registered' not in done.stderr, done.stderr
