"""Shared fixtures."""

import pytest

from ros_helpers import new_domain, Processes

#: the files whose tests take longest (the demo, the reproduction, runs in realtime): run
#: first, so that the workers of ``make test`` (pytest-xdist) do not wait on one of them at
#: the end
LONGEST_FIRST = ('test_readme.py', 'test_ros_runtime.py', 'test_ros_edges.py',
                 'test_custom_controller.py', 'test_demo.py', 'test_reproduce.py',
                 'test_robot_sim.py', 'test_colcon_install.py', 'test_cluster.py',
                 'test_analysis_cli.py', 'test_diagnostics.py')


def pytest_collection_modifyitems(items):
    """Order the collected tests: the longest files first, the rest as collected."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture
def procs(tmp_path, request):
    """Start ROS processes in a test-unique domain; all are stopped afterwards."""
    # `pytest -m "not ros"` must leave out every test that starts ROS processes
    assert request.node.get_closest_marker('ros'), f'{request.node.name} needs pytest.mark.ros'
    processes = Processes(tmp_path, new_domain())
    yield processes
    processes.stop_all()
