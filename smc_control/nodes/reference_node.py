"""
Reference node: publishes the desired trajectory, one control period ahead of /clock.

``/reference`` (trajectory_msgs/JointTrajectory, one point with positions,
velocities and accelerations) comes from the ``reference.*`` parameters: by
default sin(pi t) and cos(pi t) for the arm (thesis 3.55).  On the /clock tick
of time t it publishes the point stamped t + 1/rate (and, at the first tick,
the one stamped t), so the reference of a step is already at the controllers
when the plant publishes that step's state: the loop's critical path is one
round trip, plant to controller and back, instead of two.
"""

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .endpoints import publisher, subscription
from .plant_node import stamp_of
from .ros_params import DeclaredParams
from .. import config as run_config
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
        shared = [p for p in run_config.run_params(system) if p.name in run_config.SHARED_RUN_KEYS]
        self.period_ns = int(round(1e9 / self.declared.declare(shared)['rate']))
        self.published_ns = -1
        self.clock_ns = -1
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
        now_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        # a repeated tick is the plant nudging a stalled step: send that step's points again
        repeat = now_ns <= self.clock_ns
        self.clock_ns = now_ns
        for t_ns in (now_ns, now_ns + self.period_ns):
            if repeat or t_ns > self.published_ns:
                self._publish(t_ns)
                self.published_ns = max(self.published_ns, t_ns)

    def _publish(self, t_ns):
        point = self.trajectory(t_ns / 1e9)
        out = JointTrajectory()
        out.header.stamp = stamp_of(t_ns)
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
