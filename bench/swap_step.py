"""
Benchmark (not a test): how far from its requested time a lockstep swap lands.

Each round runs the default ``arm_sim`` in lockstep, as fast as the graph
allows, for ``DURATION`` simulated seconds with a swap from ``smc`` to
``rbf_smc`` wanted at ``T``, three ways in alternating rounds:

* ``asked at T``: a node follows /clock and, once it passes T, asks for the
  swap with no time (the only way before ``switch_at``): the loop runs on
  while the request travels;
* ``--at T``: the same node asks 0.5 s before T with ``switch_at = T``
  (``switch_controller --at T``);
* ``switch_to``: the swap is stated at start (``-p switch_to:=rbf_smc -p
  switch_at:=T``).

It prints, per way, the error of the applied swap (the bag's
``active_controller`` stamp minus T) in steps: mean, max, and how many
rounds it was refused.  Usage: ``python bench/swap_step.py [ROUNDS]``.
"""

import os
import statistics
import subprocess
import sys
import tempfile

BIN = os.path.dirname(sys.executable)
T, DURATION, RATE = 2.0, 3.0, 1000.0


def one_round(way: str, directory: str, index: int, domain: int):
    """Run one lockstep run with the swap asked ``way``; return the error in steps or None."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from smc_control.bag import contract
    from smc_control.bag.reader import read_run
    from smc_control.nodes.switch import set_controller
    bag = os.path.join(directory, f'{way.replace(" ", "_")}-{index}')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))
    command = [os.path.join(BIN, 'arm_sim'), '--ros-args', '-p', f'duration:={DURATION}',
               '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}', '--log-level', 'error']
    if way == 'switch_to':
        command += ['-p', 'switch_to:=rbf_smc', '-p', f'switch_at:={T}']
    plant = subprocess.Popen(command, env=env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node('swap_bench', context=context)
    now = [0.0]
    node.create_subscription(Clock, '/clock', lambda m: now.__setitem__(
        0, contract.seconds(contract.stamp_ns(m.clock))), 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        if way != 'switch_to':  # discovered before the clock is followed, as a user's shell
            from rcl_interfaces.srv import SetParametersAtomically
            node.create_client(SetParametersAtomically,
                               '/arm_sim/set_parameters_atomically').wait_for_service(60.0)
            ask_at = T if way == 'asked at T' else T - 0.5
            while now[0] < ask_at and plant.poll() is None:
                executor.spin_once(timeout_sec=0.01)
            ok, reason = set_controller(node, '/arm_sim', 'rbf_smc', executor=executor,
                                        at=T if way == '--at T' else -1.0)
            if not ok:
                print(f'{way}, round {index + 1}: refused: {reason}', file=sys.stderr)
        plant.wait(timeout=300)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        if plant.poll() is None:
            plant.kill()
    switches = read_run(bag).switches
    return round((switches[1][0] - T) * RATE) if len(switches) > 1 else None


def main(rounds: int = 20) -> None:
    """Run ``rounds`` rounds of each way, alternating; print the errors."""
    ways = ('asked at T', '--at T', 'switch_to')
    errors = {way: [] for way in ways}
    domain = 60 + os.getpid() % 30
    with tempfile.TemporaryDirectory() as directory:
        for index in range(rounds):
            for way in ways:
                errors[way].append(one_round(way, directory, index, domain))
            print(f'round {index + 1}/{rounds}', file=sys.stderr)
    print(f'lockstep swap wanted at t = {T:g} s, {rounds} runs each; error in steps '
          f'({1e3 / RATE:g} ms)')
    for way in ways:
        done = [e for e in errors[way] if e is not None]
        summary = (f'mean {statistics.mean(done):.1f}, max {max(done)}, min {min(done)}'
                   if done else 'never applied')
        print(f'  {way:<11} {summary}; refused or missed {len(errors[way]) - len(done)}')


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
