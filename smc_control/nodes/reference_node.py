"""
Reference node: publishes the desired trajectory ahead of /clock.

``/reference`` (trajectory_msgs/JointTrajectory, one point with positions,
velocities and accelerations) comes from the ``reference.*`` parameters: by
default sin(pi t) and cos(pi t) for the arm (thesis 3.55).  In lockstep the
plant ticks /clock every n control periods (``rate / clock_rate``), in
realtime every period; on the tick of time t this node publishes one message
per period for every stamp up to t + n/rate not yet sent (at the first tick
from t itself), so the reference of a step is already at the controllers
when the plant publishes that step's state: the loop's critical path is one
round trip, plant to controller and back.
"""

import sys

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from . import wire
from .barrier import wait_to_reach_recorder
from .endpoints import publisher, subscription
from .process import probed, spin_nodes
from .ros_params import declare_plant, DeclaredParams, honour_sim_time
from .. import config as run_config
from ..bag import contract, fixed
from ..parameters import Param
from ..systems import get_system, SYSTEMS
from ..trajectories import Trajectory


class ReferenceNode(Node):
    """Publish the reference of one system."""

    def __init__(self, system_name: str, node_name: str = 'reference', **node_kwargs):
        """Declare the reference parameters and create the endpoints."""
        system = get_system(system_name)
        super().__init__(node_name, **node_kwargs)
        honour_sim_time(self)
        self.declared = DeclaredParams(self)
        if system.specialize_for is not None:  # a URDF arm: its joints come from the plant
            system, _ = declare_plant(self.declared, system)
        self.names = list(system.joint_names)
        shared = [p for p in run_config.run_params(system) if p.name in run_config.SHARED_RUN_KEYS]
        shared = self.declared.declare(shared)
        self.thread_priority = self.declared.declare(
            [run_config.THREAD_PRIORITY])['thread_priority']
        self.period_ns = contract.step_ns(1, 1.0 / shared['rate'])
        self.lead_ns = run_config.clock_interval(shared) * self.period_ns
        self.published_ns = -1
        self.clock_ns = -1
        values = self.declared.declare(system.reference_params, prefix='reference.',
                                       on_change=self._on_change)
        self.values = dict(values)
        self.trajectory = Trajectory(self.values)
        self.wire = fixed.reference(self.names)
        self.publisher = publisher(self, JointTrajectory, contract.REFERENCE)
        self.rejects = wire.Rejects(self.get_logger())
        subscription(self, Clock, contract.CLOCK, self._on_clock, raw=True)

    def _on_change(self, name, value):
        self.values[name.split('.', 1)[1]] = value
        self.trajectory = Trajectory(self.values)

    def _on_clock(self, data):
        msg = wire.deserialize(data, Clock)
        if msg is None:
            return self.rejects(contract.CLOCK, 'not a Clock')
        problem = contract.stamp_problem(msg.clock)
        if problem:
            return self.rejects(contract.CLOCK, problem)
        now_ns = contract.stamp_ns(msg.clock)
        # a repeated tick is the plant nudging a stalled step: send that step's points again
        repeat = now_ns <= self.clock_ns
        self.clock_ns = now_ns
        sent = not repeat and self.published_ns >= now_ns
        first = self.published_ns + self.period_ns if sent else now_ns
        if self.published_ns < 0:
            wait_to_reach_recorder(self, (self.publisher,))
        for t_ns in range(first, now_ns + self.lead_ns + 1, self.period_ns):
            self._publish(t_ns)
        self.published_ns = max(self.published_ns, now_ns + self.lead_ns)

    def _publish(self, t_ns):
        point = self.trajectory(contract.seconds(t_ns))
        self.publisher.publish(self.wire.encode(t_ns, point.position.tolist(),
                                                point.velocity.tolist(),
                                                point.acceleration.tolist()))


def main(args=None) -> int:
    """Run the ``reference`` executable: ``reference --ros-args -p system:=pendulum``."""

    def build(_):
        with probed((Param('system', 'arm', 'system: ' + ', '.join(SYSTEMS),
                           choices=tuple(SYSTEMS)),)) as probe:
            return [ReferenceNode(probe['system'])]
    return spin_nodes(sys.argv if args is None else args, build)
