"""
The main job (``make demo``): a recorded ROS 2 arm run with a controller swap, analyzed.

Starts ``arm_sim`` (the plant ``/arm_sim``, the reference node and every arm
controller as separate nodes over DDS, localhost only, in a domain of its own)
for 10 s of simulated time in lockstep as fast as the graph allows, switches
the active controller from ``smc`` to ``rbf_smc`` through the plant's
parameter service once simulated time passes 5 s, records the run to a new
bag under ``runs/``, and prints the analysis of both segments.
"""

import os
import subprocess
import sys
import time


def _wait_for_half_time(domain: int, plant, half: float) -> float:
    """Follow /clock until ``half`` seconds; switch; return the sim time of the request."""
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from .nodes.switch import set_controller
    from .progress import Progress
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node('demo_switcher', context=context)
    now = [0.0]
    node.create_subscription(Clock, '/clock', lambda m: now.__setitem__(
        0, m.clock.sec + m.clock.nanosec * 1e-9), 10)
    try:
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        progress = Progress('simulated time')
        while now[0] < half and plant.poll() is None:
            executor.spin_once(timeout_sec=0.1)
            progress(now[0] / (2 * half))
        requested = now[0]
        ok, reason = set_controller(node, '/arm_sim', 'rbf_smc', executor=executor)
        print(f'switch to rbf_smc requested at t = {requested:.3f} s: '
              f'{"done" if ok else reason}', file=sys.stderr)
        while plant.poll() is None:
            executor.spin_once(timeout_sec=0.1)
            progress(min(now[0] / (2 * half), 0.999))
        progress(1.0)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    return requested


def main(duration: float = 10.0) -> int:
    """Run the demo; return the exit code."""
    from .analysis.report import analyze, format_text
    from .bag.reader import read_run
    os.makedirs('runs', exist_ok=True)
    bag = os.path.join('runs', time.strftime('demo-%Y%m%d-%H%M%S'))
    domain = 50 + os.getpid() % 40
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    arm_sim = os.path.join(os.path.dirname(sys.executable), 'arm_sim')
    command = [arm_sim, '--ros-args', '-p', f'duration:={duration}', '-p', 'mode:=lockstep',
               '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}', '--log-level', 'warn']
    print(' '.join(command), file=sys.stderr)
    plant = subprocess.Popen(command, env=env)
    try:
        _wait_for_half_time(domain, plant, duration / 2)
        code = plant.wait()
    finally:
        if plant.poll() is None:
            plant.terminate()
            plant.wait()
    if code != 0:
        print(f'arm_sim exited with {code}', file=sys.stderr)
        return code
    print(format_text(analyze(read_run(bag))))
    print(f'\nbag: {bag}  (smc_control analyze {bag} --plots DIR for the figures)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
