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
        'smc_control.systems', 'smc_control.loop.single', 'smc_control.loop.batch',
        'smc_control.studies.reproduce', 'smc_control.bag.reader', 'smc_control.bag.writer',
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
    """
    Return {module: modules of the package it imports}, imports inside functions too.

    ``from . import name`` points at the module ``name`` where there is one,
    else at the package (a name its ``__init__`` defines).
    """
    modules = {}
    for path in sorted(ROOT.rglob('*.py')):
        parts = list(path.relative_to(ROOT.parent).with_suffix('').parts)
        package = parts[:-1]
        modules['.'.join(parts if parts[-1] != '__init__' else package)] = (path, package)
    graph = {}
    for name, (path, package) in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - node.level + 1]
                    module = '.'.join(base + ([node.module] if node.module else []))
                elif (node.module or '').startswith('smc_control'):
                    module = node.module
                else:
                    continue
                submodules = {f'{module}.{alias.name}' for alias in node.names} & set(modules)
                targets |= submodules
                if len(submodules) < len(node.names):
                    targets.add(module)
            elif isinstance(node, ast.Import):
                targets |= {alias.name for alias in node.names}
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def circles(graph):
    """Return the import circles of ``graph``: its strongly connected sets of modules."""
    order, low, stack, found = {}, {}, [], []

    def visit(module):
        order[module] = low[module] = len(order)
        stack.append(module)
        for target in sorted(graph[module]):
            if target not in order:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in stack:
                low[module] = min(low[module], order[target])
        if low[module] == order[module]:
            members = []
            while not members or members[-1] != module:
                members.append(stack.pop())
            if len(members) > 1:
                found.append(sorted(members))
    for module in sorted(graph):
        if module not in order:
            visit(module)
    return found


def test_the_package_imports_no_circle():
    """No module of the package needs, through any chain of imports, itself."""
    graph = package_imports()
    assert len(graph) > 70 and 'smc_control.loop.compiled.kernels' in graph
    assert circles(graph) == []


def test_the_circle_finder_finds_a_circle_hidden_in_a_function():
    graph = package_imports()
    graph['smc_control.loop.plant'] = graph['smc_control.loop.plant'] | {'smc_control.cli'}
    assert any('smc_control.loop.plant' in members for members in circles(graph))


def test_every_system_has_its_plant_executable_and_nothing_else_does(monkeypatch):
    """setup.py reads the executables from systems.py: each runs its own system's loop."""
    from importlib.metadata import entry_points
    from smc_control.nodes import launch
    from smc_control.systems import SYSTEMS
    plants = {entry.name: entry for entry in entry_points(group='console_scripts')
              if entry.value.startswith('smc_control.nodes.launch:')}
    assert set(plants) == {system.executable for system in SYSTEMS.values()}
    started = []
    monkeypatch.setattr(launch, 'run_system', lambda name, argv: started.append(name) or 0)
    for system in SYSTEMS.values():
        assert plants[system.executable].load()() == 0
        assert started[-1] == system.name, system.executable
    with pytest.raises(AttributeError):
        launch.no_such_sim


HEAVY = ('numpy', 'numba', 'scipy', 'matplotlib', 'rosbags', 'mcap', 'pinocchio', 'dask',
         'distributed', 'rclpy')


def modules_after(argv):
    """Return the top-level modules loaded by ``smc_control`` with ``argv``, in a new process."""
    code = ('import sys\nfrom smc_control.cli import main\ntry:\n'
            f'    main({argv!r})\nexcept SystemExit:\n    pass\n'
            'print("\\n" + " ".join(sorted({m.split(".")[0] for m in sys.modules})))')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          check=True, env={**__import__('os').environ,
                                           'SMC_CONTROL_COMPILED': 'auto'})
    return set(done.stdout.splitlines()[-1].split())


def test_help_loads_no_heavy_library_and_a_short_run_only_numpy():
    assert modules_after(['--help']).isdisjoint(HEAVY)
    loaded = modules_after(['simulate', '--duration', '1', '--quiet'])
    assert 'numpy' in loaded and 'smc_control' in loaded
    assert loaded.isdisjoint(set(HEAVY) - {'numpy'}), loaded & set(HEAVY)


def test_the_swap_command_loads_no_model():
    # switch_controller needed two strictness names from config, and with it every system,
    # model and controller, numpy included: about half of its imports
    done = subprocess.run([sys.executable, '-c', 'import sys\nimport smc_control.nodes.switch\n'
                           'print(" ".join(sorted({m.split(".")[0] for m in sys.modules})))'],
                          capture_output=True, text=True, check=True)
    loaded = set(done.stdout.split())
    assert 'rclpy' in loaded and loaded.isdisjoint(set(HEAVY) - {'rclpy'}), loaded & set(HEAVY)
