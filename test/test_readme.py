"""The README's command blocks, run as written, in order, in a fresh directory."""

import os
from pathlib import Path
import re
import signal
import subprocess

import numpy as np
import pytest
from ros_helpers import new_domain, ROOT, ros_env
from smc_control.bag.reader import read_run

pytestmark = pytest.mark.ros

#: the README's sh blocks by their first line: run here, or where else they are run
RUN_HERE = ('. .venv/bin/activate', 'arm_sim --ros-args -p duration:=0.0 &',
            'smc_control simulate --system urdf')
ELSEWHERE = {'make demo': '.ci/run (make test) and test_demo.py (the demo itself)',
             'dask scheduler': 'test_cluster.py (a real scheduler and workers)',
             'cd ~/ws/src': 'test_colcon_install.py (colcon build, ros2 run and launch as '
                            'they run here: ros2cli is not installable)'}


def sh_blocks():
    """Return the README's sh blocks, in order."""
    text = (Path(ROOT) / 'README.md').read_text()
    return re.findall(r'```sh\n(.*?)```', text, re.S)


def test_every_block_is_run_somewhere():
    for block in sh_blocks():
        first = block.splitlines()[0]
        assert first.startswith(RUN_HERE) or first.startswith(tuple(ELSEWHERE)), first


@pytest.fixture(scope='module')
def ran(tmp_path_factory):
    """Run the blocks of RUN_HERE, in order, in one shell in a fresh directory, with T=1."""
    here = tmp_path_factory.mktemp('readme')
    for name in ('.venv', 'config', 'smc_control'):  # what the blocks name in a clone
        os.symlink(os.path.join(ROOT, name), here / name)
    script = '\n'.join(block for block in sh_blocks() if block.startswith(RUN_HERE))
    env = dict(ros_env(new_domain()), T='1')
    env.pop('VIRTUAL_ENV', None)
    # a file, not a pipe: the background jobs of a failed block would hold a pipe open
    # after the shell has ended, and the test would wait for them
    log = here / 'output.txt'
    with open(log, 'w') as out:
        shell = subprocess.Popen(['bash', '-e', '-c', script], cwd=here, env=env, text=True,
                                 stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        shell.wait(timeout=400)
    except subprocess.TimeoutExpired:
        running = subprocess.run(['ps', '-o', 'pid,etime,args', '-s', str(shell.pid)],
                                 capture_output=True, text=True).stdout
        pytest.fail(f'the blocks ran over 400 s; still running:\n{running}\n'
                    f'their output ended:\n{log.read_text()[-3000:]}')
    finally:
        try:  # whatever the blocks left running (a failed block, its background jobs)
            os.killpg(shell.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    output = log.read_text()
    return here, shell.returncode, output


def test_the_blocks_run_as_written(ran):
    here, code, output = ran
    assert code == 0, output[-4000:]
    for path in ('runs/rbf/metadata.yaml', 'runs/rbf.json', 'runs/rbf-plots/tracking_error.png',
                 'runs/rbf.gif',
                 'runs/compare', 'runs/reproduce/REPORT.md', 'runs/smc_tuned.yaml',
                 'runs/continuous/metadata.yaml',
                 'runs/mc', 'runs/sampling/sampling.png', 'runs/ur5e/metadata.yaml'):
        assert (here / path).exists(), path
    assert 'recovered' in output


def test_the_ros_runs_of_the_blocks_did_what_their_comments_say(ran):
    here, code, _ = ran
    assert code == 0
    swapped = read_run(str(here / 'runs/ros1'))
    assert [name for _, name in swapped.switches][:2] == ['smc', 'rbf_smc']
    stated = read_run(str(here / 'runs/ros2'))
    assert [name for _, name in stated.switches] == ['smc', 'rbf_smc'] and len(stated.time) == 1000
    recorded = read_run(str(here / 'runs/any'))  # the plant waited for the recorder
    assert len(recorded.time) == 1000 and np.all(np.diff(recorded.time) > 0)
    assert len(recorded.commands['smc'].time) == 1000
    killed = read_run(str(here / 'runs/killed'))  # recovered; the partial bag is kept
    assert len(killed.time) > 0 and (here / 'runs/killed.partial').is_dir()
    assert len(read_run(str(here / 'runs/ur5e-ros')).time) > 0
