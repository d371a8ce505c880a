"""
``switch_controller NAME [--at T] [--strictness strict|best_effort] [--node /arm_sim]``.

Changes the active controller from a shell.  The pip install has no ros2cli,
so this is the equivalent of setting the plant node's ``switch_at``,
``switch_strictness`` and ``controller`` parameters in one
``set_parameters_atomically`` request: the swap takes effect at the first step
at or after simulated time T (without ``--at``, at the next step), and a T
already past is refused.  It prints the node's answer (the reason, if refused).
"""

import argparse
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..cli import number
from ..strictness import BEST_EFFORT, STRICT


#: seconds a request waits for its answer before it is sent again
RETRY_AFTER = 2.0


def set_controller(node: Node, target: str, name: str, timeout: float = 10.0,
                   executor=None, at: float = -1.0, strictness: str = 'strict', say=None):
    """
    Ask ``target`` to switch to ``name`` at simulated time ``at``; return (ok, reason).

    ``say(line)``, when given, is told once if the plant is not there at once.
    """
    from rclpy.executors import SingleThreadedExecutor
    from rcl_interfaces.srv import SetParametersAtomically
    client = node.create_client(SetParametersAtomically, f'{target}/set_parameters_atomically')
    if not client.wait_for_service(timeout_sec=min(1.0, timeout)):
        if say:
            say(f'{target}: waiting for the plant (up to {timeout:g} s)')
        if not client.wait_for_service(timeout_sec=max(0.0, timeout - 1.0)):
            return False, f'no parameter service at {target} (is the plant running?)'
    request = SetParametersAtomically.Request(parameters=[
        Parameter('switch_at', value=float(at)).to_parameter_msg(),
        Parameter('switch_strictness', value=strictness).to_parameter_msg(),
        Parameter('controller', value=name).to_parameter_msg()])
    if executor is None:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    deadline = time.monotonic() + timeout
    while True:
        # a service can be discovered before its response path is: a request sent that
        # early may go unanswered, so it is sent again (setting a value twice is harmless)
        future = client.call_async(request)
        executor.spin_until_future_complete(
            future, timeout_sec=max(0.1, min(RETRY_AFTER, deadline - time.monotonic())))
        if future.done():
            result = future.result().result
            return result.successful, result.reason
        client.remove_pending_request(future)
        if time.monotonic() >= deadline:
            return False, f'{target} did not answer'


def main(args=None) -> int:
    """Entry point; exit code 0 if switched, 1 if refused or unreachable."""
    parser = argparse.ArgumentParser(prog='switch_controller', description=__doc__)
    parser.add_argument('controller')
    parser.add_argument('--at', type=number(low=0.0), default=-1.0, metavar='T',
                        help='simulated time [s] of the swap: the first step at or after T '
                        '(default: the next step)')
    parser.add_argument('--strictness', choices=(STRICT, BEST_EFFORT), default=STRICT,
                        help='a new controller missing or that cannot be activated: strict '
                        'refuses the swap, best_effort deactivates the old one and runs on '
                        'with zero effort (default strict)')
    parser.add_argument('--node', default='/arm_sim', help='plant node (default /arm_sim)')
    parser.add_argument('--timeout', type=number(low=0.1, high=3600.0), default=30.0,
                        help='seconds to wait for the plant and its answer (default 30: a '
                        'plant just started may take that long to come up on a busy machine)')
    argv = sys.argv[1:] if args is None else args
    options = parser.parse_args(rclpy.utilities.remove_ros_args(['x'] + argv)[1:])
    rclpy.init(args=['switch_controller'] + argv)
    node = Node('switch_controller')
    try:
        ok, reason = set_controller(node, options.node, options.controller, options.timeout,
                                    at=options.at, strictness=options.strictness,
                                    say=lambda line: print(line, file=sys.stderr, flush=True))
    finally:
        node.destroy_node()
        rclpy.shutdown()
    if ok:
        when = f' at t = {options.at:g} s' if options.at >= 0 else ''
        print(f'{options.node}: controller -> {options.controller}{when}')
        return 0
    print(f'{options.node}: refused: {reason}', file=sys.stderr)
    return 1
