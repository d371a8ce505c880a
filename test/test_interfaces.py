"""interfaces/build.py: what it builds, and what it leaves to an install that has it."""

import importlib.util
import os
import shutil

import pytest
from ros_helpers import ROOT

spec = importlib.util.spec_from_file_location(
    'build', os.path.join(ROOT, 'interfaces', 'build.py'))
build = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build)


def test_the_vendored_packages_and_their_interfaces():
    assert [p.name for p in build.packages()] == ['controller_manager_msgs', 'tf2_msgs']
    by_name = {p.name: build.interfaces(p) for p in build.packages()}
    assert by_name['tf2_msgs'] == [('msg', 'TFMessage')]
    assert by_name['controller_manager_msgs'] == [
        ('msg', 'ChainConnection'), ('msg', 'ControllerState'), ('srv', 'ListControllers'),
        ('srv', 'SwitchController')]
    for package in build.packages():
        assert (package / 'LICENSE').is_file() and (package / 'package.xml').is_file()


def test_a_package_built_here_from_these_files_is_used(tmp_path):
    for package in build.packages():
        assert build.installed(package) == 'built here'


def test_an_edited_package_is_built_again(tmp_path):
    package = tmp_path / 'tf2_msgs'
    shutil.copytree(os.path.join(ROOT, 'interfaces', 'tf2_msgs'), package)
    (package / 'CMakeLists.txt').write_text((package / 'CMakeLists.txt').read_text() + '\n')
    assert build.installed(package) is None  # importable, but from other files


def test_a_package_another_install_has_is_used_as_it_is(tmp_path):
    """As a full ROS install's tf2_msgs would be: here, the std_msgs wheel's std_msgs."""
    package = tmp_path / 'std_msgs'
    (package / 'msg').mkdir(parents=True)
    (package / 'msg' / 'String.msg').write_text('string data\n')
    where = build.installed(package)
    assert where is not None and where.endswith(os.path.join('site-packages', 'std_msgs'))


@pytest.mark.parametrize('kind', ['msg', 'srv'])
def test_a_package_that_does_not_import_is_built(tmp_path, kind):
    package = tmp_path / 'no_such_msgs'
    (package / kind).mkdir(parents=True)
    (package / kind / f'Thing.{kind}').write_text('int32 x\n' + ('---\n' if kind == 'srv' else ''))
    assert build.installed(package) is None
    commands = build.commands(package, tmp_path / 'build')
    assert [command[1] for command in commands] == ['-S', '--build', '--install']
    assert f'-DCMAKE_PROJECT_INCLUDE={build.HERE / "python_headers.cmake"}' in commands[0]
