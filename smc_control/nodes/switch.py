"""
``switch_controller NAME [--node /arm_sim]``: change the active controller from a shell.

The pip install has no ros2cli, so this is the one-line equivalent of
``ros2 param set /arm_sim controller NAME``: it calls the plant node's
SetParameters service and prints the node's answer (the reason, if refused).
"""

import argparse
import sys

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter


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
    future = client.call_async(request)
    if executor is None:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    if not future.done():
        return False, f'{target} did not answer'
    result = future.result().results[0]
    return result.successful, result.reason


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
