"""
``switch_controller NAME [--node /arm_sim]``: change the active controller from a shell.

The pip install has no ros2cli, so this is the one-line equivalent of
``ros2 param set /arm_sim controller NAME``: it calls the plant node's
SetParameters service and prints the node's answer (the reason, if refused).
"""

import argparse
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter


#: seconds a request waits for its answer before it is sent again
RETRY_AFTER = 2.0


def set_controller(node: Node, target: str, name: str, timeout: float = 10.0,
                   executor=None):
    """Ask ``target`` to switch to ``name``; return (successful, reason)."""
    from rclpy.executors import SingleThreadedExecutor
    from rcl_interfaces.srv import SetParameters
    client = node.create_client(SetParameters, f'{target}/set_parameters')
    if not client.wait_for_service(timeout_sec=timeout):
        return False, f'no parameter service at {target} (is the plant running?)'
    request = SetParameters.Request(
        parameters=[Parameter('controller', value=name).to_parameter_msg()])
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
            result = future.result().results[0]
            return result.successful, result.reason
        client.remove_pending_request(future)
        if time.monotonic() >= deadline:
            return False, f'{target} did not answer'


def main(args=None) -> int:
    """Entry point; exit code 0 if switched, 1 if refused or unreachable."""
    parser = argparse.ArgumentParser(prog='switch_controller', description=__doc__)
    parser.add_argument('controller')
    parser.add_argument('--node', default='/arm_sim', help='plant node (default /arm_sim)')
    parser.add_argument('--timeout', type=float, default=10.0)
    argv = sys.argv[1:] if args is None else args
    options = parser.parse_args(rclpy.utilities.remove_ros_args(['x'] + argv)[1:])
    rclpy.init(args=['switch_controller'] + argv)
    node = Node('switch_controller')
    try:
        ok, reason = set_controller(node, options.node, options.controller, options.timeout)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    if ok:
        print(f'{options.node}: controller -> {options.controller}')
        return 0
    print(f'{options.node}: refused: {reason}', file=sys.stderr)
    return 1
