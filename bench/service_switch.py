"""
The controller manager's switch_controller in lockstep, and the live /tf rate in realtime.

Not a test: figures for the benchmarks page.  ``RUNS`` lockstep runs of ``arm_sim``
each get one ``switch_controller`` request (activate rbf_smc, deactivate smc, as
``ros2 control switch_controllers`` sends it) at a random moment; the plant's log
says at which step the request arrived and at which it was applied, and the bag at
which step rbf_smc became active.  Then one realtime run at 1 kHz: /tf messages
received per wall second by a subscriber of the built tf2_msgs type, against
/joint_states in the same run (the baseline: one of each per step).

Usage: python bench/service_switch.py [RUNS]
"""

import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time

import rclpy
import rclpy.duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

BIN = os.path.dirname(sys.executable)
ENV = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID='77',
           PYTHONUNBUFFERED='1')


def spin_until(executor, predicate, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError
        executor.spin_once(timeout_sec=0.01)


def one_switch(folder, index, executor, node, delay):
    from controller_manager_msgs.srv import SwitchController
    from sensor_msgs.msg import JointState
    from smc_control.bag.reader import read_run
    bag = os.path.join(folder, f'run{index}')
    log = open(os.path.join(folder, f'run{index}.log'), 'w+')
    sim = subprocess.Popen([f'{BIN}/arm_sim', '--ros-args', '-p', 'duration:=0.0',
                            '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}'],
                           stdout=log, stderr=subprocess.STDOUT, env=ENV)
    states = []
    subscription = node.create_subscription(JointState, '/joint_states', states.append, 10)
    client = node.create_client(SwitchController, '/controller_manager/switch_controller')
    try:
        spin_until(executor, lambda: states and client.service_is_ready())
        end = time.monotonic() + delay
        spin_until(executor, lambda: time.monotonic() > end)
        request = SwitchController.Request(activate_controllers=['rbf_smc'],
                                           deactivate_controllers=['smc'], strictness=0,
                                           activate_asap=False)
        request.timeout = rclpy.duration.Duration(seconds=5.0).to_msg()
        future = client.call_async(request)
        spin_until(executor, future.done)
        count = len(states)
        spin_until(executor, lambda: len(states) > count + 100)
    finally:
        node.destroy_subscription(subscription)
        node.destroy_client(client)
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=60)
    log.seek(0)
    text = log.read()
    requested, applied = (int(x) for x in re.search(
        r'at step (\d+) \(requested at step (\d+)\)', text).groups()[::-1])
    run = read_run(bag)
    in_bag = round(run.switches[1][0] * 1000)
    return future.result().ok, requested, applied, in_bag


def tf_rate(executor, node, seconds=5.0):
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage
    sim = subprocess.Popen([f'{BIN}/arm_sim', '--ros-args', '-p', 'mode:=realtime',
                            '-p', 'duration:=0.0', '-p', 'real_time_factor:=1.0'],
                           stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, env=ENV)
    got = {'tf': 0, 'states': 0}
    node.create_subscription(TFMessage, '/tf', lambda m: got.__setitem__('tf', got['tf'] + 1),
                             1000)
    node.create_subscription(JointState, '/joint_states',
                             lambda m: got.__setitem__('states', got['states'] + 1), 1000)
    try:
        spin_until(executor, lambda: got['tf'] > 100)
        start, before = time.monotonic(), dict(got)
        spin_until(executor, lambda: time.monotonic() - start > seconds, timeout=seconds + 5)
        wall = time.monotonic() - start
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=60)
    return {k: (got[k] - before[k]) / wall for k in got}


def main():
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    rclpy.init(domain_id=77)
    node = Node('bench_switch')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    random.seed(1)
    results = []
    with tempfile.TemporaryDirectory() as folder:
        for index in range(runs):
            results.append(one_switch(folder, index, executor, node, random.uniform(0.1, 1.0)))
            ok, requested, applied, in_bag = results[-1]
            print(f'run {index + 1}/{runs}: ok {ok}, requested at step {requested}, applied '
                  f'at step {applied}, rbf_smc active in the bag from step {in_bag}', flush=True)
    gaps = [applied - requested for _, requested, applied, _ in results]
    agree = sum(applied == in_bag for _, _, applied, in_bag in results)
    print(f'{runs} runs: applied - requested = {sorted(set(gaps))} steps; the bag agrees with '
          f'the log in {agree} of {runs}; all ok: {all(r[0] for r in results)}')
    rate = tf_rate(executor, node)
    print(f'realtime 1 kHz: /tf {rate["tf"]:.0f} messages/s, /joint_states '
          f'{rate["states"]:.0f} messages/s (ratio {rate["tf"] / rate["states"]:.3f})')
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
