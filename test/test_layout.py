"""The layout shows the architecture: what imports what."""

import ast
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent / 'smc_control'

CORE = ('smc_control.models.two_link_arm', 'smc_control.models.pendulum',
        'smc_control.models.cartpole', 'smc_control.controllers.arm_rbf_smc',
        'smc_control.controllers.pendulum_rbf', 'smc_control.trajectories',
        'smc_control.systems', 'smc_control.simulation', 'smc_control.batch',
        'smc_control.reproduce', 'smc_control.bag.reader', 'smc_control.bag.writer',
        'smc_control.analysis.report', 'smc_control.analysis.swap')


def imported_after(module):
    done = subprocess.run([sys.executable, '-c', f'import sys, {module}; '
                           'print("\\n".join(sorted(sys.modules)))'],
                          capture_output=True, text=True, check=True)
    return set(done.stdout.split())


@pytest.mark.parametrize('module', CORE)
def test_the_numpy_core_and_the_bag_tools_import_no_ros(module):
    assert not {m for m in imported_after(module) if m.split('.')[0] in ('rclpy', 'rcl_interfaces')
                or m.startswith('smc_control.nodes')}


def package_imports():
    """Return {module: modules of the package it imports}, imports inside functions too."""
    graph = {}
    for path in sorted(ROOT.rglob('*.py')):
        parts = list(path.relative_to(ROOT.parent).with_suffix('').parts)
        package = parts[:-1] if parts[-1] != '__init__' else parts[:-1]
        name = '.'.join(parts if parts[-1] != '__init__' else parts[:-1])
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[:len(package) - node.level + 1]
                module = '.'.join(base + ([node.module] if node.module else []))
                targets |= {module} | {f'{module}.{alias.name}' for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and (node.module or '').startswith(
                    'smc_control'):
                targets.add(node.module)
        graph[name] = targets
    return {name: {t for t in targets if t in graph and t != name}
            for name, targets in graph.items()}


def test_the_nodes_import_no_circle():
    """A node's own entry point and the one-process loop must not need each other."""
    graph = package_imports()
    nodes = [name for name in graph if name.startswith('smc_control.nodes')]

    def reaches(start, goal, seen):
        return any(t == goal or (t not in seen and reaches(t, goal, seen | {t}))
                   for t in graph[start])
    assert [name for name in nodes if reaches(name, name, {name})] == []


def test_every_system_has_its_plant_executable_and_nothing_else_does():
    """setup.py reads the executables from systems.py: each resolves to its system's loop."""
    from importlib.metadata import entry_points
    from smc_control.nodes import launch
    from smc_control.systems import SYSTEMS
    plants = {entry.name: entry for entry in entry_points(group='console_scripts')
              if entry.value.startswith('smc_control.nodes.launch:')}
    assert set(plants) == {system.executable for system in SYSTEMS.values()}
    for system in SYSTEMS.values():
        main = plants[system.executable].load()
        assert callable(main) and system.name in main.__doc__
    with pytest.raises(AttributeError):
        launch.no_such_sim
