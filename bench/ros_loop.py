"""
Benchmark (not a test): the ROS 2 loop over real DDS on localhost.

Prints, in one run:

* lockstep steps per second of ``arm_sim -p plant_only:=true`` with the
  ``smc`` controller and the reference node in separate processes;
* the round-trip rate of a bare rclpy ping-pong between two processes,
  measured the same way (Float64MultiArray, the loop's QoS, one
  SingleThreadedExecutor per process), and the ratio of the two (goal: 0.8);
* for realtime mode at 1 kHz, the fraction of steps that got a fresh command
  and the command latency percentiles.
"""

import os
import re
import statistics
import subprocess
import sys
import time

BIN = os.path.dirname(sys.executable)
ENV = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
           ROS_DOMAIN_ID=str(60 + os.getpid() % 30))
ROUND_TRIPS = 3000
ROUNDS = 5

ECHO = """
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from smc_control.nodes.endpoints import publisher, subscription
rclpy.init()
node = Node('echo')
pub = publisher(node, Float64MultiArray, '/pong')
subscription(node, Float64MultiArray, '/ping', pub.publish)
executor = SingleThreadedExecutor()
executor.add_node(node)
try:
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
except Exception:  # terminated by the benchmark
    pass
"""


def ping_pong() -> float:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray
    from smc_control.nodes.endpoints import publisher, subscription
    echo = subprocess.Popen([sys.executable, '-c', ECHO], env=ENV)
    os.environ.update(ENV)
    rclpy.init()
    node = Node('pinger')
    got = []
    pub = publisher(node, Float64MultiArray, '/ping')
    subscription(node, Float64MultiArray, '/pong', lambda m: got.append(1))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while pub.get_subscription_count() == 0 or node.count_publishers('/pong') == 0:
            executor.spin_once(timeout_sec=0.05)
        message = Float64MultiArray(data=[0.0, 0.0])
        for _ in range(100):  # warm up and make sure the path is matched
            got.clear()
            pub.publish(message)
            while not got:
                executor.spin_once(timeout_sec=0.5)
        start = time.perf_counter()
        for _ in range(ROUND_TRIPS):
            got.clear()
            pub.publish(message)
            while not got:
                executor.spin_once(timeout_sec=0.5)
        return ROUND_TRIPS / (time.perf_counter() - start)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        echo.terminate()
        echo.wait()


def loop(mode: str, duration: float) -> str:
    others = [subprocess.Popen([os.path.join(BIN, 'reference'), '--ros-args', '-p',
                                'system:=arm'], env=ENV, stderr=subprocess.DEVNULL),
              subprocess.Popen([os.path.join(BIN, 'controller'), '--ros-args', '-p',
                                'type:=smc'], env=ENV, stderr=subprocess.DEVNULL)]
    rtf = '0.0' if mode == 'lockstep' else '1.0'
    try:
        if mode == 'realtime':  # let discovery settle so the first steps are not all late
            time.sleep(3.0)
        done = subprocess.run([os.path.join(BIN, 'arm_sim'), '--ros-args', '-p',
                               'plant_only:=true', '-p', f'mode:={mode}', '-p',
                               f'real_time_factor:={rtf}', '-p', f'duration:={duration}'],
                              env=ENV, capture_output=True, text=True, timeout=600)
    finally:
        for proc in others:
            proc.terminate()
            proc.wait()
    line = [x for x in done.stderr.splitlines() if 'steps in' in x]
    if done.returncode != 0 or not line:
        raise RuntimeError(done.stderr)
    return line[-1]


def main():
    # the machine is shared: alternate the two measurements and pair each round's rates
    loop_rates, pong_rates = [], []
    for _ in range(ROUNDS):
        lockstep = loop('lockstep', 3.0)
        loop_rates.append(float(re.search(r'\((\d+) steps/s\)', lockstep).group(1)))
        pong_rates.append(ping_pong())
    ratios = [a / b for a, b in zip(loop_rates, pong_rates)]
    print(f'lockstep, plant | controller | reference in 3 processes: '
          f'{statistics.median(loop_rates):,.0f} steps/s (median of {ROUNDS} rounds)')
    print(f'bare rclpy ping-pong between 2 processes: {statistics.median(pong_rates):,.0f} '
          'round trips/s')
    print(f'ratio: {statistics.median(ratios):.2f} median of paired rounds, range '
          f'{min(ratios):.2f} to {max(ratios):.2f} (goal >= 0.8)')
    realtime = loop('realtime', 10.0)
    steps = int(re.search(r'(\d+) steps in', realtime).group(1))
    fresh = int(re.search(r'(\d+) fresh commands', realtime).group(1))
    latency = re.search(r'command latency (.*)$', realtime).group(1)
    print(f'realtime at 1 kHz: {fresh}/{steps} steps with a fresh command '
          f'({100 * fresh / steps:.2f} %, goal >= 99 %); latency {latency}')


if __name__ == '__main__':
    main()
