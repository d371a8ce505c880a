"""Write rosbag2 MCAP bags (metadata version 9, CDR) with rosbags."""

import os
from typing import Callable, Optional

from rosbags.rosbag2 import StoragePlugin, Writer
import yaml

from . import contract
from ..config import clock_interval
from ..simulation import SimulationResult


class BagExistsError(FileExistsError):
    """The target bag directory exists already; nothing is overwritten."""


class BagWriter:
    """A rosbag2 writer whose topics are registered on first use."""

    def __init__(self, path: str):
        """Open a new bag at ``path``, refusing to touch an existing one."""
        if os.path.exists(path):
            raise BagExistsError(f'bag {path} exists already; choose a new directory '
                                 '(nothing was overwritten)')
        self.path = path
        self._writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}
        self.counts = {}

    def connection(self, topic: str, msgtype: str):
        """Return the connection of ``topic``, adding it on first use."""
        if topic not in self._connections:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=contract.TYPESTORE)
            self.counts[topic] = 0
        return self._connections[topic]

    def write_raw(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        """Write already serialized CDR bytes."""
        self._writer.write(self.connection(topic, msgtype), int(t_ns), data)
        self.counts[topic] += 1

    def write(self, topic: str, t_ns: int, message) -> None:
        """Serialize and write a typestore message."""
        self.write_raw(topic, message.__msgtype__, t_ns, contract.serialize(message))

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self):
        """Use as a context manager."""
        return self

    def __exit__(self, *exc):
        """Close on leaving the block, also on errors, so the bag stays readable."""
        self.close()


def run_config_text(result_config) -> str:
    """Return the YAML recorded on /run_config: system name plus the params file."""
    return yaml.safe_dump({'system': result_config.system.name,
                           'params': result_config.as_params_file()}, sort_keys=False)


def write_result(result: SimulationResult, path: str,
                 progress: Optional[Callable[[float], None]] = None) -> dict:
    """Write an offline run to a new bag; return the message count per topic."""
    config = result.config
    system = config.system
    names = system.joint_names
    controller = config.controller
    n_joints = len(names)
    with BagWriter(path) as bag:
        bag.write(contract.RUN_CONFIG, 0, contract.string(run_config_text(config)))
        bag.write(contract.active_controller_topic(system.node_name), 0,
                  contract.string(controller))
        steps = len(result.time)
        clock_every = clock_interval(config.run)
        report_every = max(1, steps // 100)
        for k in range(steps):
            t_ns = int(round(result.time[k] * 1e9))
            effort = _joint_effort(result.effort[k], n_joints)
            if k % clock_every == 0:  # as the plant node ticks it
                bag.write(contract.CLOCK, t_ns, contract.clock(t_ns))
            bag.write(contract.JOINT_STATES, t_ns, contract.joint_state(
                t_ns, names, result.state[k, :n_joints], result.state[k, n_joints:], effort))
            bag.write(contract.REFERENCE, t_ns, contract.trajectory(
                t_ns, names, result.ref_position[k], result.ref_velocity[k],
                result.ref_acceleration[k]))
            bag.write(contract.commands_topic(controller), t_ns,
                      contract.float_array(result.command[k]))
            bag.write(contract.state_topic(controller), t_ns,
                      contract.float_array(result.internals[k], result.labels))
            if progress and (k + 1) % report_every == 0:
                progress((k + 1) / steps)
        return dict(bag.counts)


def _joint_effort(effort, n_joints: int):
    """Pad the input vector to one effort per joint (the cart-pole's pole is unactuated)."""
    padded = [0.0] * n_joints
    padded[:len(effort)] = list(effort)
    return padded
