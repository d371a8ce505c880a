"""Parameters as ROS users expect: the command line wins, use_sim_time is honoured."""

import shutil
import subprocess

import pytest
from rcl_interfaces.srv import GetParameters
from ros_helpers import BIN, new_domain, ROOT, ros_env, Watcher
from smc_control.bag.reader import read_run
from smc_control.nodes import ros_params

pytestmark = pytest.mark.ros


def test_command_line_values_are_parsed_per_node():
    ros_params.use_command_line([
        'arm_sim', '-p', 'ignored:=1', '--ros-args', '-p', 'duration:=1.0', '--param',
        'bag:=b', '-p', 'smc:lambda:=[2.0, 3.0]', '-p', '/ns/smc:k:=4', '-p', 'text:=a:b',
        '--params-file', 'x.yaml', '--', '-p', 'after:=1'])
    assert ros_params._COMMAND_LINE == [
        (None, 'duration', 1.0), (None, 'bag', 'b'), ('smc', 'lambda', [2.0, 3.0]),
        ('ns/smc', 'k', 4), (None, 'text', 'a:b')]
    ros_params.use_command_line([])


def test_command_line_wins_over_the_shipped_params_file(tmp_path):
    """The file's arm_sim section says 10 s and no bag; -p says 1 s and bag b."""
    (tmp_path / 'config').mkdir()
    shutil.copy(f'{ROOT}/config/arm.yaml', tmp_path / 'config' / 'arm.yaml')
    done = subprocess.run(
        [f'{BIN}/arm_sim', '--ros-args', '--params-file', 'config/arm.yaml',
         '-p', 'duration:=1.0', '-p', 'bag:=b'],
        cwd=tmp_path, env=ros_env(new_domain()), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert len(read_run(str(tmp_path / 'b')).time) == 1000


def test_a_node_prefixed_value_wins_too(tmp_path):
    done = subprocess.run(
        [f'{BIN}/arm_sim', '--ros-args', '--params-file', f'{ROOT}/config/arm.yaml',
         '-p', 'arm_sim:duration:=0.25', '-p', 'real_time_factor:=0.0',
         '-p', f'arm_sim:bag:={tmp_path / "b"}'],
        env=ros_env(new_domain()), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert len(read_run(str(tmp_path / 'b')).time) == 250


def get_parameter(watcher, node, name):
    client = watcher.node.create_client(GetParameters, f'/{node}/get_parameters')
    assert client.wait_for_service(timeout_sec=30.0)
    # a service can be discovered before its response path is: a request sent that early
    # may never be answered, so ask again
    for _ in range(6):
        future = client.call_async(GetParameters.Request(names=[name]))
        watcher.executor.spin_until_future_complete(future, timeout_sec=5.0)
        if future.done():
            return future.result().values[0].bool_value
        client.remove_pending_request(future)
    pytest.fail(f'/{node} did not answer get_parameters')


def test_use_sim_time_is_what_the_user_sets(procs, tmp_path):
    sections = tmp_path / 'sim.yaml'
    sections.write_text('reference:\n  ros__parameters:\n    use_sim_time: true\n'
                        'smc:\n  ros__parameters:\n    use_sim_time: false\n')
    procs.start('controller', '--ros-args', '-p', 'type:=smc', '-r', '__node:=default')
    procs.start('controller', '--ros-args', '-p', 'type:=smc', '-r', '__node:=sim',
                '-p', 'use_sim_time:=true')
    # the command line wins over the file's section for the node itself
    procs.start('controller', '--ros-args', '-p', 'type:=smc', '--params-file',
                str(sections), '-p', 'use_sim_time:=true')
    procs.start('reference', '--ros-args', '--params-file', str(sections))
    with Watcher(procs.domain) as watcher:
        assert get_parameter(watcher, 'default', 'use_sim_time') is False
        assert get_parameter(watcher, 'sim', 'use_sim_time') is True
        assert get_parameter(watcher, 'smc', 'use_sim_time') is True
        assert get_parameter(watcher, 'reference', 'use_sim_time') is True
