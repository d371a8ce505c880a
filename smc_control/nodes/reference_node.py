"""
Reference node: publishes the desired trajectory on every /clock tick.

For each /clock message it publishes ``/reference`` (trajectory_msgs/
JointTrajectory, one point with positions, velocities and accelerations,
stamped with the clock time), from the ``reference.*`` parameters: by default
sin(pi t) and cos(pi t) for the arm (thesis 3.55).
"""

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .endpoints import publisher, subscription
from .ros_params import DeclaredParams
from ..bag import contract
from ..parameters import Param
from ..systems import get_system, SYSTEMS
from ..trajectories import Trajectory


class ReferenceNode(Node):
    """Publish the reference of one system."""

    def __init__(self, system_name: str, node_name: str = 'reference', **node_kwargs):
        """Declare the reference parameters and create the endpoints."""
        system = get_system(system_name)
        node_kwargs.setdefault('parameter_overrides', [])
        node_kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=True))
        super().__init__(node_name, **node_kwargs)
        self.names = list(system.joint_names)
        self.declared = DeclaredParams(self)
        values = self.declared.declare(system.reference_params, prefix='reference.',
                                       on_change=self._on_change)
        self.values = dict(values)
        self.trajectory = Trajectory(self.values)
        self.publisher = publisher(self, JointTrajectory, contract.REFERENCE)
        subscription(self, Clock, contract.CLOCK, self._on_clock)

    def _on_change(self, name, value):
        self.values[name.split('.', 1)[1]] = value
        self.trajectory = Trajectory(self.values)

    def _on_clock(self, msg):
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        point = self.trajectory(t)
        out = JointTrajectory()
        out.header.stamp = msg.clock
        out.joint_names = self.names
        out.points = [JointTrajectoryPoint(positions=point.position.tolist(),
                                           velocities=point.velocity.tolist(),
                                           accelerations=point.acceleration.tolist())]
        self.publisher.publish(out)


def main(args=None) -> int:
    """Run the ``reference`` executable: ``reference --ros-args -p system:=pendulum``."""
    from .controller_node import _probe_params
    from .launch import spin_nodes

    def build(context_args):
        probe = _probe_params(context_args, (
            Param('system', 'arm', 'system: ' + ', '.join(SYSTEMS), choices=tuple(SYSTEMS)),))
        return [ReferenceNode(probe['system'])]
    return spin_nodes(sys.argv if args is None else args, build)
