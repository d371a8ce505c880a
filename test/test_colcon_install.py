"""Build the package with colcon as the README says; check what ros2 run and launch rely on."""

import importlib
import os
from pathlib import Path
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ElementTree

from ament_index_python import get_package_prefix, get_package_share_directory
import numpy as np
import pytest
from ros_helpers import new_domain, ROOT, ros_env
from rosbags.rosbag2 import Reader
from smc_control.bag.reader import read_run
from smc_control.descriptions import shipped
from smc_control.systems import SYSTEMS
import yaml

SETUP = open(os.path.join(ROOT, 'setup.py')).read()
#: the console scripts setup.py lists, and one per system (setup.py reads them from systems.py)
EXECUTABLES = re.findall(r"'(\w+) = smc_control[\w.]*:\w+'", SETUP) + [
    system.executable for system in SYSTEMS.values()]
SITE = f'python{sys.version_info[0]}.{sys.version_info[1]}'


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build a workspace with the package in src/, with the README's command."""
    ws = tmp_path_factory.mktemp('ws')
    source = ws / 'src' / 'smc_control'
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', 'runs', '*.egg-info', '__pycache__'))
    bindir = os.path.dirname(sys.executable)
    env = dict(os.environ, PATH=f'{bindir}:{os.environ["PATH"]}')
    build = subprocess.run(
        ['bash', '-c', 'colcon build --packages-select smc_control && . install/setup.bash '
         '&& echo "AMENT_PREFIX_PATH=$AMENT_PREFIX_PATH" && echo "PYTHONPATH=$PYTHONPATH"'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    return ws, build.stdout


@pytest.fixture(autouse=True)
def sourced(workspace, monkeypatch):
    """Give the tests the ament index that ``. install/setup.bash`` gives a shell."""
    path = re.search(r'^AMENT_PREFIX_PATH=(.*)$', workspace[1], re.M).group(1)
    monkeypatch.setenv('AMENT_PREFIX_PATH', path)


def test_colcon_build_installs_the_ros2_run_layout(workspace):
    ws, sourced = workspace
    prefix = ws / 'install' / 'smc_control'
    # install/setup.bash puts the package where ros2 run and Python look
    assert f'AMENT_PREFIX_PATH={prefix}' in sourced
    assert str(prefix / 'lib' / SITE / 'site-packages') in sourced
    assert {'arm_sim', 'pendulum_sim', 'cartpole_sim', 'robot_sim', 'controller', 'reference',
            'recorder', 'switch_controller', 'smc_control', 'pd_controller'} <= set(EXECUTABLES)
    # every system's plant executable is installed
    assert {system.node_name for system in SYSTEMS.values()} <= set(EXECUTABLES)
    for name in EXECUTABLES:
        path = prefix / 'lib' / 'smc_control' / name
        assert path.is_file() and os.access(path, os.X_OK), name
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'smc_control').is_file()
    assert (prefix / 'share' / 'smc_control' / 'package.xml').is_file()
    for system in ('arm', 'pendulum', 'cartpole'):
        assert (prefix / 'share' / 'smc_control' / 'config' / f'{system}.yaml').is_file()
    for name in shipped():
        assert (prefix / 'share' / 'smc_control' / 'urdf' / f'{name}.urdf').is_file()
    # every module is installed (a directory without __init__.py was left out, and the
    # editable install of the development tree hid it)
    site = prefix / 'lib' / SITE / 'site-packages'
    modules = {path.relative_to(ROOT) for path in (Path(ROOT) / 'smc_control').rglob('*.py')}
    assert modules <= {path.relative_to(site) for path in site.rglob('*.py')}
    # and the C++ the package builds on first use (the Pinocchio bridge)
    sources = {path.relative_to(ROOT) for path in (Path(ROOT) / 'smc_control').rglob('*.cpp')}
    assert sources and sources <= {path.relative_to(site) for path in site.rglob('*.cpp')}
    for launch in os.listdir(os.path.join(ROOT, 'launch')):
        assert (prefix / 'share' / 'smc_control' / 'launch' / launch).is_file()
    probe = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import '
         'get_package_share_directory as g; print(g("smc_control"))'],
        env=dict(os.environ, AMENT_PREFIX_PATH=str(prefix)), capture_output=True, text=True)
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == str(prefix / 'share' / 'smc_control')
    # the installed entry point runs (help needs no ROS graph)
    helped = subprocess.run([str(prefix / 'lib' / 'smc_control' / 'smc_control'), '--help'],
                            capture_output=True, text=True, env=installed_env(prefix))
    assert helped.returncode == 0 and 'simulate' in helped.stdout
    # the installed package finds its shipped descriptions by name
    run = subprocess.run([str(prefix / 'lib' / 'smc_control' / 'smc_control'), 'simulate',
                          '--system', 'urdf', '--set', 'plant.urdf=ur5e', '--duration', '0.01',
                          '--quiet'], capture_output=True, text=True, env=installed_env(prefix),
                         cwd=ws)
    assert run.returncode == 0, run.stderr
    assert 'wrist_3_joint' in run.stdout


def installed_env(prefix, domain=None):
    env = ros_env(domain) if domain is not None else dict(os.environ)
    env['PYTHONFAULTHANDLER'] = '1'
    env['PYTHONPATH'] = str(prefix / 'lib' / SITE / 'site-packages')
    return env


def launch_value(text, type_name=None):
    """
    Return a ``<param value=>`` as launch types it: by YAML rules, '' kept as ''.

    ros2/launch ``launch/utilities/type_utils.py`` (jazzy), ``coerce_to_type``: with no
    data type ``convert_as_yaml`` forwards an empty string, else ``yaml.safe_load``; a
    ``type="str"`` attribute (``frontend/type_utils.py``) keeps the text as it is.
    """
    if type_name is not None:
        assert type_name == 'str', type_name
        return text
    return yaml.safe_load(text) if text else text


def perform(name, args, values):
    """
    Perform one substitution of a launch file, as ros2/launch and launch_ros (jazzy) do.

    ``var``: the argument's value.  ``find-pkg-share``: the package's share folder
    (``FindPackageShare``, through the ament index).  ``command``
    (``launch/substitutions/command.py``): ``shlex.split`` of the text run with stdout
    and stderr captured; a non-zero exit or any stderr fails (``on_stderr`` 'fail').
    ``eval`` (``launch/substitutions/python_expression.py``): each comma-separated
    module of the second argument (default ``math``) imported, its name bound, ``math``'s
    names bound too, and ``str(eval(expression, {}, names))``.
    """
    if name == 'var':
        return values[args[0]]
    if name == 'find-pkg-share':
        return get_package_share_directory(args[0])
    if name == 'command':
        result = subprocess.run(shlex.split(args[0]), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, universal_newlines=True)
        assert result.returncode == 0 and not result.stderr, result.stderr
        return result.stdout
    assert name == 'eval' and len(args) in (1, 2), name
    modules = [m.strip() for m in args[1].split(',')] if len(args) == 2 else ['math']
    names = {}
    for module in map(importlib.import_module, modules):
        if module.__name__ == 'math':
            names.update(vars(module))
        names[module.__name__] = module
    return str(eval(args[0], {}, names))


def substitute(text, values):
    """
    Expand every ``$(name args...)`` of ``text``, nested ones first, by launch's grammar.

    ros2/launch ``share/launch/frontend/grammar.lark`` (jazzy): arguments are separated
    by one space, each unquoted or in single or double quotes, and may hold
    substitutions themselves.  Backslash escapes are not used by the package's files,
    so they fail here.
    """
    assert '\\' not in text, text

    def expand(i, stop):
        out = ''
        while i < len(text) and text[i] not in stop:
            if text.startswith('$(', i):
                value, i = call(i + 2)
                out += value
            else:
                out += text[i]
                i += 1
        return out, i

    def call(i):
        name = re.match(r'[A-Za-z][\w-]*', text[i:]).group(0)
        i += len(name)
        args = []
        while text[i] == ' ':
            quote = text[i + 1] if text[i + 1] in '\'"' else ''
            if quote:
                arg, i = expand(i + 2, quote)
                i += 1
            else:
                arg, i = expand(i + 1, ' )\'"')
            args.append(arg)
        assert text[i] == ')', text
        return perform(name, args, values), i + 1
    expanded, end = expand(0, '')
    assert end == len(text)
    return expanded


def launch_commands(path, prefix, folder, **given):
    """
    Return the command line of every node ``path`` starts, exactly as ros2 launch builds it.

    From ros2/launch_ros ``launch_ros/actions/node.py`` (jazzy): the command is the
    executable, then ``--ros-args``, then ``-r __node:=NAME`` when the node has a
    ``name=``; each ``<param from=>`` adds ``--params-file FILE``; each ``<param name=
    value=>`` is a parameter dict of its own (``Node.parse_nested_parameters``) that
    ``_create_params_file_from_dict`` dumps into a new file (here: in ``folder``) under
    the node's full name when it has a name and a namespace, else under ``/**``, and
    passes as ``--params-file`` in document order.  A node runs
    from its prefix's ``lib/PKG`` (``ExecutableInPackage``).  Only what the package's
    files use is understood (arg, node, param, if, type="str"); anything else fails the
    test, so a file cannot say more than this reading checks.
    """
    root = ElementTree.parse(path).getroot()
    assert root.tag == 'launch'
    args = {}
    share = prefix / 'share'
    commands = []
    for element in root:
        assert element.tag in ('arg', 'node'), element.tag
        if element.tag == 'arg':
            assert set(element.attrib) <= {'name', 'default', 'description'}
            name = element.get('name')
            args[name] = str(given.pop(name)) if name in given else \
                substitute(element.get('default'), args)
            continue
        assert set(element.attrib) <= {'pkg', 'exec', 'name', 'output', 'if', 'on_exit'}
        # ExecuteProcess.parse (ros2/launch, execute_process.py): only 'shutdown' exists
        assert element.get('on_exit') in (None, 'shutdown')
        condition = element.get('if')
        # evaluate_condition_expression (ros2/launch, conditions): true/1, false/0, or fail
        if condition is not None:
            value = substitute(condition, args).strip().lower()
            assert value in ('true', '1', 'false', '0'), value
            if value in ('false', '0'):
                continue
        package = element.get('pkg')
        executable = Path(get_package_prefix(package)) / 'lib' / package / element.get('exec')
        assert executable.is_file(), executable
        argv = [str(executable), '--ros-args']
        if element.get('name'):  # launch names a node by remapping every node of the process
            argv += ['-r', f'__node:={element.get("name")}']
        for param in element:
            assert param.tag == 'param' and set(param.attrib) in (
                {'from'}, {'name', 'value'}, {'name', 'value', 'type'})
            if param.get('from'):
                params_file = substitute(param.get('from'), args)
                assert params_file.startswith(str(share / 'smc_control')), params_file
                assert os.path.isfile(params_file), params_file
                argv += ['--params-file', params_file]
            else:  # no namespace= in our files: the node's name is not fully specified
                value = launch_value(substitute(param.get('value'), args),
                                     param.get('type'))
                with tempfile.NamedTemporaryFile('w', prefix='launch_params_', dir=folder,
                                                 delete=False) as handle:
                    yaml.dump({'/**': {'ros__parameters': {param.get('name'): value}}},
                              handle, default_flow_style=False)
                argv += ['--params-file', handle.name]
        commands.append(argv)
    assert not given, f'no such launch arguments: {given}'
    return commands


def start_all(commands, prefix, domain, tmp_path):
    processes = []
    for i, argv in enumerate(commands):
        log = open(tmp_path / f'{i}.log', 'w+')
        processes.append((subprocess.Popen(argv, env=installed_env(prefix, domain), cwd=tmp_path,
                                           stdout=log, stderr=subprocess.STDOUT), log))
    return processes


def stop_all(processes):
    for proc, _ in processes:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    for proc, log in processes:
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            # where it hangs: faulthandler (PYTHONFAULTHANDLER) prints every thread's stack
            proc.send_signal(signal.SIGABRT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()


def output(processes, i):
    """Return what process ``i`` printed (its log may be closed: it is read by name)."""
    log = processes[i][1]
    if not log.closed:
        log.flush()
    with open(log.name) as stream:
        return stream.read()


def ends_the_launch(path):
    """Return the executables whose exit shuts the launch down (``on_exit="shutdown"``)."""
    return [node.get('exec') for node in ElementTree.parse(path).getroot().iter('node')
            if node.get('on_exit') == 'shutdown']


def launch_until_the_plant_ends(commands, prefix, tmp_path, timeout=180):
    """Start the processes, wait for the first (the plant) to end well, stop the rest."""
    processes = start_all(commands, prefix, new_domain(), tmp_path)
    try:
        assert processes[0][0].wait(timeout=timeout) == 0, output(processes, 0)
    finally:
        stop_all(processes)  # as launch's Shutdown, which on_exit="shutdown" asks for
    return processes


def recorded_settings(bag, node='arm_sim'):
    """Return the run parameters a bag's /run_config says its plant ran with."""
    return read_run(str(bag)).run_config['params'][node]['ros__parameters']


@pytest.mark.ros
def test_one_process_launch_file_runs_as_written(workspace, tmp_path):
    # issue 24: launch_ros passes <param> entries as a /** file after config/arm.yaml, whose
    # own arm_sim section used to win: the run took 10 s and wrote no bag
    ws, _ = workspace
    prefix = ws / 'install' / 'smc_control'
    bag = tmp_path / 'one'
    commands = launch_commands(prefix / 'share' / 'smc_control' / 'launch' / 'arm_sim.launch.xml',
                               prefix, tmp_path, duration=2.0, bag=bag, controller='rbf_smc',
                               real_time_factor=0.0, mode='lockstep')
    assert [os.path.basename(c[0]) for c in commands] == ['arm_sim']
    assert '-p' not in commands[0]  # launch passes every <param> as a file
    assert ends_the_launch(prefix / 'share' / 'smc_control' / 'launch' / 'arm_sim.launch.xml') \
        == ['arm_sim']
    launch_until_the_plant_ends(commands, prefix, tmp_path)
    run = read_run(str(bag))
    assert len(run.time) == 2000
    assert [name for _, name in run.switches] == ['rbf_smc']
    settings = recorded_settings(bag)
    assert (settings['duration'], settings['controller'], settings['mode'],
            settings['real_time_factor'], settings['bag']) == (2.0, 'rbf_smc', 'lockstep', 0.0,
                                                               str(bag))


@pytest.mark.ros
def test_multi_process_launch_file_runs_as_written(workspace, tmp_path):
    ws, _ = workspace
    prefix = ws / 'install' / 'smc_control'
    launch = prefix / 'share' / 'smc_control' / 'launch' / 'arm_multi_process.launch.xml'
    assert 'recorder' not in [os.path.basename(c[0])
                              for c in launch_commands(launch, prefix, tmp_path)]
    commands = launch_commands(launch, prefix, tmp_path, duration=2.0, record='true',
                               bag=tmp_path / 'multi', controller='computed_torque')
    assert [os.path.basename(c[0]) for c in commands] == [
        'arm_sim', 'reference', 'controller', 'controller', 'controller', 'controller',
        'recorder']
    assert ends_the_launch(launch) == ['arm_sim']
    processes = launch_until_the_plant_ends(commands, prefix, tmp_path)
    for i, (proc, _) in enumerate(processes):
        assert proc.returncode == 0, (commands[i], output(processes, i))
    run = read_run(str(tmp_path / 'multi'))
    assert set(run.commands) == {'computed_torque'}  # the others stay inactive, silent
    assert [name for _, name in run.switches] == ['computed_torque']
    # the plant waited for the recorder and never ran ahead of it: nothing was lost
    assert len(run.time) == 2000 and np.all(np.diff(run.time) == pytest.approx(1e-3))
    assert len(run.commands['computed_torque'].time) == 2000
    recorder = output(processes, len(processes) - 1)
    assert np.isfinite(run.ref_position).all(), output(processes, 1) + recorder
    assert '/joint_states: 2000 kept, 0 lost in transit' in recorder, recorder
    settings = recorded_settings(tmp_path / 'multi')
    assert (settings['duration'], settings['plant_only']) == (2.0, True)


@pytest.mark.ros
@pytest.mark.parametrize('system', [s for s in SYSTEMS.values() if s.executable != 'arm_sim'],
                         ids=lambda s: s.executable)
def test_every_plant_has_a_launch_file_that_runs_as_written(workspace, tmp_path, system):
    ws, _ = workspace
    prefix = ws / 'install' / 'smc_control'
    launch = prefix / 'share' / 'smc_control' / 'launch' / f'{system.executable}.launch.xml'
    bag = tmp_path / 'run'
    commands = launch_commands(launch, prefix, tmp_path, duration=0.5, bag=bag,
                               controller='rbf_smc')
    assert [os.path.basename(c[0]) for c in commands] == [system.executable]
    assert ends_the_launch(launch) == [system.executable]
    launch_until_the_plant_ends(commands, prefix, tmp_path)
    run = read_run(str(bag))
    assert len(run.time) == 500 and [name for _, name in run.switches] == ['rbf_smc']
    settings = recorded_settings(bag, system.executable)
    assert (settings['duration'], settings['controller']) == (0.5, 'rbf_smc')


def params_given(argv):
    """Return the parameters a node's ``--params-file`` files give it, the last one winning."""
    given = {}
    for i, arg in enumerate(argv):
        if arg == '--params-file':
            with open(argv[i + 1]) as handle:
                for section in yaml.safe_load(handle).values():
                    given.update(section['ros__parameters'])
    return given


@pytest.mark.ros
def test_the_ur5e_launch_starts_robot_state_publisher_where_it_is_installed(
        workspace, tmp_path, monkeypatch):
    ws, _ = workspace
    prefix = ws / 'install' / 'smc_control'
    launch = prefix / 'share' / 'smc_control' / 'launch' / 'robot_sim.launch.xml'
    alone = launch_commands(launch, prefix, tmp_path)
    assert [os.path.basename(c[0]) for c in alone] == ['robot_sim']
    assert params_given(alone[0])['publish_tf'] is True  # the plant gives /tf itself
    # robot_state_publisher installed, as the ament index knows a package: its marker and
    # its executable (not run: the package is not installable here)
    other = tmp_path / 'rsp_install'
    (other / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (other / 'share' / 'ament_index' / 'resource_index' / 'packages' /
     'robot_state_publisher').write_text('')
    executable = other / 'lib' / 'robot_state_publisher' / 'robot_state_publisher'
    executable.parent.mkdir(parents=True)
    executable.write_text('')
    monkeypatch.setenv('AMENT_PREFIX_PATH',
                       f'{other}{os.pathsep}{os.environ["AMENT_PREFIX_PATH"]}')
    bag = tmp_path / 'run'
    commands = launch_commands(launch, prefix, tmp_path, duration=0.5, bag=bag)
    assert [c[0] for c in commands] == [alone[0][0], str(executable)]
    urdf = prefix / 'share' / 'smc_control' / 'urdf' / 'ur5e.urdf'
    assert params_given(commands[1]) == {'robot_description': urdf.read_text()}
    assert params_given(commands[0])['publish_tf'] is False
    # robot_state_publisher:=false leaves it out, and the plant gives /tf again
    without = launch_commands(launch, prefix, tmp_path, robot_state_publisher='false')
    assert len(without) == 1 and params_given(without[0])['publish_tf'] is True
    # the plant as launched beside it leaves live /tf to it, and still records /tf
    processes = launch_until_the_plant_ends(commands[:1], prefix, tmp_path)
    assert 'publish_tf is false: robot_state_publisher gives them' in output(processes, 0)
    with Reader(bag) as reader:
        recorded = {c.topic: c.msgcount for c in reader.connections}
    assert recorded['/tf'] == 500 and recorded['/robot_description'] == 1
