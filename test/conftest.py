"""Shared fixtures."""

import pytest

from ros_helpers import new_domain, Processes


@pytest.fixture
def procs(tmp_path):
    """Start ROS processes in a test-unique domain; all are stopped afterwards."""
    processes = Processes(tmp_path, new_domain())
    yield processes
    processes.stop_all()
