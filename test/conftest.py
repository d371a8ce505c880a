"""Shared fixtures."""

import pytest

from ros_helpers import new_domain, Processes


@pytest.fixture
def procs(tmp_path, request):
    """Start ROS processes in a test-unique domain; all are stopped afterwards."""
    # `pytest -m "not ros"` must leave out every test that starts ROS processes
    assert request.node.get_closest_marker('ros'), f'{request.node.name} needs pytest.mark.ros'
    processes = Processes(tmp_path, new_domain())
    yield processes
    processes.stop_all()
