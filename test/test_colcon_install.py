"""Build the package with colcon and check what ``ros2 run`` relies on."""

import os
import re
import subprocess
import sys

from ros_helpers import ROOT

SETUP = open(os.path.join(ROOT, 'setup.py')).read()
EXECUTABLES = re.findall(r"'(\w+) = smc_control[\w.]*:\w+'", SETUP)


def test_colcon_build_installs_the_ros2_run_layout(tmp_path):
    colcon = os.path.join(os.path.dirname(sys.executable), 'colcon')
    build = subprocess.run(
        [colcon, 'build', '--base-paths', ROOT, '--build-base', str(tmp_path / 'build'),
         '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = tmp_path / 'install' / 'smc_control'
    assert {'arm_sim', 'pendulum_sim', 'cartpole_sim', 'controller', 'reference', 'recorder',
            'switch_controller', 'smc_control'} <= set(EXECUTABLES)
    for name in EXECUTABLES:
        path = prefix / 'lib' / 'smc_control' / name
        assert path.is_file() and os.access(path, os.X_OK), name
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'smc_control').is_file()
    assert (prefix / 'share' / 'smc_control' / 'package.xml').is_file()
    for system in ('arm', 'pendulum', 'cartpole'):
        assert (prefix / 'share' / 'smc_control' / 'config' / f'{system}.yaml').is_file()
    probe = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import '
         'get_package_share_directory as g; print(g("smc_control"))'],
        env=dict(os.environ, AMENT_PREFIX_PATH=str(prefix)), capture_output=True, text=True)
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == str(prefix / 'share' / 'smc_control')
    # the installed entry point runs (help needs no ROS graph)
    helped = subprocess.run([str(prefix / 'lib' / 'smc_control' / 'smc_control'), '--help'],
                            capture_output=True, text=True,
                            env=dict(os.environ, PYTHONPATH=str(
                                prefix / 'lib' / f'python{sys.version_info[0]}.'
                                f'{sys.version_info[1]}' / 'site-packages')))
    assert helped.returncode == 0 and 'simulate' in helped.stdout
