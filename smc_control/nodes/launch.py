"""
The loop in one process: a system's plant, reference and controllers as separate nodes.

Each system's executable (``System.executable``: ``arm_sim``,
``pendulum_sim``, ``cartpole_sim``, ``robot_sim``) starts its plant node, the
reference node and one node per controller of the system, all as separate
nodes on one executor; ``-p plant_only:=true`` starts the plant alone so that
the others can run in other processes.  SIGINT and
SIGTERM stop the run cleanly (the bag is closed).  Exit codes: 0 done,
1 the run failed (the plant diverged), 2 bad parameters.
"""

import sys

from .controller_node import ControllerNode
from .executor import loop_executor
from .plant_node import PlantNode
from .process import apply_thread_priority, fail, init, on_stop, SETUP_ERRORS, shutdown
from .reference_node import ReferenceNode
from ..systems import get_system, SYSTEMS


def run_system(system_name, argv) -> int:
    """Run a system's loop (plant, reference, controllers); return the exit code."""
    init(argv)
    executor = loop_executor()
    nodes = []
    try:
        plant = PlantNode(system_name)
        nodes.append(plant)
        if not plant.config.run['plant_only']:
            nodes.append(ReferenceNode(system_name))
            for name in plant.system.controllers:
                if name != 'none':
                    nodes.append(ControllerNode(system_name, name))
    except SETUP_ERRORS as error:
        shutdown(executor, nodes)
        return fail(get_system(system_name).node_name, error)
    for node in nodes:
        executor.add_node(node)
    apply_thread_priority(plant.config.run['thread_priority'], plant.get_logger())

    def stop():
        plant.stop_requested = True
    on_stop(stop)
    try:
        return plant.run(executor)
    finally:
        shutdown(executor, nodes)


def __getattr__(executable: str):
    """
    Return the entry point of the plant executable ``executable`` (``arm_sim``, ...).

    setup.py installs one console script per ``System.executable``, each
    naming its own attribute of this module; this resolves them.
    """
    for system in SYSTEMS.values():
        if system.executable == executable:
            def main() -> int:
                return run_system(system.name, sys.argv)
            main.__doc__ = f'``{executable}``: the {system.name} loop.'
            return main
    raise AttributeError(f'module {__name__!r} has no attribute {executable!r}')
