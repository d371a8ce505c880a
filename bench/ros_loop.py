"""
Benchmark (not a test): the ROS 2 loop over real DDS on localhost.

Prints, in one run, for the default ``arm_sim`` (one process: plant,
reference and all four arm controllers, what users get), the same recording
a bag (``-p bag:=DIR``, the run users make to analyze afterwards), and the
three-process layout (``arm_sim -p plant_only:=true`` with the ``smc``
controller and the reference node in processes of their own):

* lockstep steps per second, and what recording adds to a step (goal: at
  most 10 % of the 1 ms period);
* the round-trip rate of a bare rclpy ping-pong between two processes,
  measured the same way (Float64MultiArray, the loop's QoS, rclpy's
  SingleThreadedExecutor in each process), and the ratio of the two (goal:
  0.8), from alternating rounds so that load changes on a shared machine hit
  both alike (goal for the default ``arm_sim``: 0.9); for comparison also
  the ping-pong with the loop's own ``LoopExecutor`` and timer slack
  ("tuned"), the transport floor our nodes run on;
* for realtime mode at 1 kHz, with the default scheduler and with
  ``thread_priority:=50`` (SCHED_FIFO) on plant, controller and reference,
  in alternating rounds, the fraction of steps that got a fresh command
  (goal: 99 % with p99 latency under 1 ms), counted from the controller's
  first command (the steps before are discovery, reported as missing), with
  the command latency percentiles and how often the plant fell behind and
  skipped ahead; and in the same rounds, as the ceiling, the fraction of
  ping-pong round trips (tuned, same scheduling) paced at 1 kHz that return
  within the period, and how often a lone thread's 1 ms wake-ups are half a
  period late (the host's own noise).
"""

import os
import re
import statistics
import subprocess
import sys
import tempfile

BIN = os.path.dirname(sys.executable)
ENV = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
           ROS_DOMAIN_ID=str(60 + os.getpid() % 30))
ROUND_TRIPS = 3000
PACED_ROUND_TRIPS = 10000
ROUNDS = 5
REALTIME_ROUNDS = 3

PROCESS = """
import sys
import time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from smc_control.nodes.endpoints import publisher, subscription
from smc_control.nodes.executor import LoopExecutor
from smc_control.nodes.process import apply_thread_priority, tighten_timer_slack

role, tuned, count, period, priority = sys.argv[1], sys.argv[2] == 'tuned', \\
    int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
if tuned:
    tighten_timer_slack()
rclpy.init()
node = Node(role)
executor = LoopExecutor() if tuned else SingleThreadedExecutor()
executor.add_node(node)
apply_thread_priority(priority, node.get_logger())
if role == 'echo':
    pub = publisher(node, Float64MultiArray, '/pong')
    subscription(node, Float64MultiArray, '/ping', pub.publish)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except Exception:  # terminated by the benchmark
        pass
    sys.exit(0)
got = []
pub = publisher(node, Float64MultiArray, '/ping')
subscription(node, Float64MultiArray, '/pong', lambda m: got.append(time.monotonic()))
while pub.get_subscription_count() == 0 or node.count_publishers('/pong') == 0:
    executor.spin_once(timeout_sec=0.05)
message = Float64MultiArray(data=[0.0, 0.0])
for _ in range(100):  # warm up and make sure the path is matched
    got.clear()
    pub.publish(message)
    while not got:
        executor.spin_once(timeout_sec=0.5)
within = 0
start = tick = time.monotonic()
for _ in range(count):
    got.clear()
    sent = time.monotonic()
    pub.publish(message)
    if period:  # paced: wait out the period, count round trips that came back within it
        tick += period
        while time.monotonic() < tick:
            executor.spin_once(timeout_sec=max(0.0, tick - time.monotonic()))
        within += bool(got) and got[0] - sent < period
    else:
        while not got:
            executor.spin_once(timeout_sec=0.5)
print(count / (time.monotonic() - start) if not period else within / count)
"""


def ping_pong(tuned: bool = False, count: int = ROUND_TRIPS, period: float = 0.0,
              priority: int = 0) -> float:
    """Return round trips per second, or for ``period`` > 0 the fraction back in time."""
    args = ['tuned' if tuned else 'stock', str(count), str(period), str(priority)]
    echo = subprocess.Popen([sys.executable, '-c', PROCESS, 'echo'] + args, env=ENV,
                            stderr=subprocess.DEVNULL)
    try:
        pinger = subprocess.run([sys.executable, '-c', PROCESS, 'pinger'] + args, env=ENV,
                                capture_output=True, text=True, timeout=600)
    finally:
        echo.terminate()
        echo.wait()
    if pinger.returncode != 0:
        raise RuntimeError(pinger.stderr)
    return float(pinger.stdout.split()[-1])


WAKE_UPS = """
import os
import sys
import time
from smc_control.nodes.process import tighten_timer_slack

tighten_timer_slack()
if int(sys.argv[1]):
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(sys.argv[1])))
late, tick = 0, time.monotonic()
for _ in range(5000):
    tick += 1e-3
    time.sleep(max(0.0, tick - time.monotonic()))
    late += time.monotonic() - tick > 0.5e-3
print(late / 5000)
"""


def late_wake_ups(priority: int) -> float:
    """Return the fraction of a lone thread's 1 ms wake-ups that came over 0.5 ms late."""
    done = subprocess.run([sys.executable, '-c', WAKE_UPS, str(priority)], check=True,
                          capture_output=True, text=True)
    return float(done.stdout)


LAYOUTS = ('default', 'default, recording', 'three processes')


def loop(mode: str, duration: float, priority: int = 0, layout: str = 'three processes'):
    """
    Run the loop in ``layout``; return the plant's report and how often it skipped ahead.

    ``default``: ``arm_sim`` as users start it (all nodes in one process);
    ``default, recording``: the same with ``-p bag:=`` (a bag in a temporary
    folder, removed after), the run users make to analyze afterwards;
    ``three processes``: plant, ``smc`` controller and reference apart.
    """
    scheduling = ['-p', f'thread_priority:={priority}']
    others = [] if layout.startswith('default') else [
        subprocess.Popen([os.path.join(BIN, 'reference'), '--ros-args', '-p',
                          'system:=arm'] + scheduling, env=ENV, stderr=subprocess.DEVNULL),
        subprocess.Popen([os.path.join(BIN, 'controller'), '--ros-args', '-p',
                          'type:=smc'] + scheduling, env=ENV, stderr=subprocess.DEVNULL)]
    plant_only = ['-p', 'plant_only:=true'] if others else []
    rtf = '0.0' if mode == 'lockstep' else '1.0'
    with tempfile.TemporaryDirectory() as folder:
        bag = ['-p', f'bag:={os.path.join(folder, "run")}'] if 'recording' in layout else []
        try:
            done = subprocess.run([os.path.join(BIN, 'arm_sim'), '--ros-args'] + plant_only
                                  + ['-p', f'mode:={mode}', '-p', f'real_time_factor:={rtf}',
                                     '-p', f'duration:={duration}'] + scheduling + bag,
                                  env=ENV, capture_output=True, text=True, timeout=600)
        finally:
            for proc in others:
                proc.terminate()
                proc.wait()
    line = [x for x in done.stderr.splitlines() if 'steps in' in x]
    if done.returncode != 0 or not line:
        raise RuntimeError(done.stderr)
    return line[-1], done.stderr.count('skipping ahead')


def count(name: str, report: str) -> int:
    """Read the number before ``name`` (e.g. ``fresh commands``) off a plant report."""
    return int(re.search(rf'(\d+) {name}', report).group(1))


def main():
    """Run the lockstep rounds, then the realtime rounds, and print the figures."""
    loop_rates = {layout: [] for layout in LAYOUTS}
    stock_rates, tuned_rates = [], []
    for index in range(ROUNDS):
        for layout in LAYOUTS:
            report, _ = loop('lockstep', 3.0, layout=layout)
            loop_rates[layout].append(float(re.search(r'\((\d+) steps/s\)', report).group(1)))
        stock_rates.append(ping_pong())
        tuned_rates.append(ping_pong(tuned=True))
        print(f'round {index + 1}/{ROUNDS}: default {loop_rates["default"][-1]:,.0f}, three '
              f'processes {loop_rates["three processes"][-1]:,.0f} steps/s; ping-pong '
              f'{stock_rates[-1]:,.0f} / tuned {tuned_rates[-1]:,.0f} round trips/s',
              file=sys.stderr)
    print(f'bare rclpy ping-pong between 2 processes: {statistics.median(stock_rates):,.0f} '
          f'round trips/s (tuned: {statistics.median(tuned_rates):,.0f})')
    # what recording adds to a step, from the same rounds, against the 1 ms period at 1 kHz
    costs = [1.0 / rec - 1.0 / plain for rec, plain in
             zip(loop_rates['default, recording'], loop_rates['default'])]
    print(f'recording, lockstep: {1e6 * statistics.median(costs):.0f} us a step (median of '
          f'{ROUNDS} rounds, range {1e6 * min(costs):.0f} to {1e6 * max(costs):.0f}), '
          f'{100 * statistics.median(costs) / 1e-3:.1f} % of the 1 ms period (goal <= 10 %)')
    for layout in LAYOUTS:
        rates = loop_rates[layout]
        ratios = [a / b for a, b in zip(rates, stock_rates)]
        goal = ' (goal >= 0.9)' if layout == 'default' else ''
        print(f'lockstep, {layout}: {statistics.median(rates):,.0f} steps/s (median of '
              f'{ROUNDS} rounds); against the stock ping-pong {statistics.median(ratios):.2f}, '
              f'range {min(ratios):.2f} to {max(ratios):.2f}{goal}; against the tuned one '
              f'{statistics.median([a / b for a, b in zip(rates, tuned_rates)]):.2f}')
    keys = [(layout, priority) for priority in (0, 50) for layout in LAYOUTS]
    shares, latencies, skips = ({key: [] for key in keys} for _ in range(3))
    ceilings, noise = ({0: [], 50: []} for _ in range(2))
    for index in range(REALTIME_ROUNDS):
        for priority in (0, 50):
            for layout in LAYOUTS:
                report, skipped = loop('realtime', 10.0, priority, layout)
                steps, fresh, missing = (count(name, report)
                                         for name in ('steps in', 'fresh commands', 'missing'))
                shares[layout, priority].append(100 * fresh / (steps - missing))
                latencies[layout, priority].append(
                    re.search(r'command latency (.*)$', report).group(1))
                skips[layout, priority].append(skipped)
            ceilings[priority].append(100 * ping_pong(tuned=True, count=PACED_ROUND_TRIPS,
                                                      period=1e-3, priority=priority))
            noise[priority].append(100 * late_wake_ups(priority))
        print(f'realtime round {index + 1}/{REALTIME_ROUNDS}: fresh default '
              f'{shares["default", 0][-1]:.2f} % (SCHED_FIFO {shares["default", 50][-1]:.2f} %),'
              f' three processes {shares["three processes", 0][-1]:.2f} % '
              f'({shares["three processes", 50][-1]:.2f} %); paced ping-pong '
              f'{ceilings[0][-1]:.2f} % ({ceilings[50][-1]:.2f} %); late wake-ups '
              f'{noise[0][-1]:.2f} % ({noise[50][-1]:.2f} %)', file=sys.stderr)
    for priority in (0, 50):
        scheduling = f'thread_priority {priority}' if priority else 'default scheduler'
        for layout in LAYOUTS:
            values = shares[layout, priority]
            median = statistics.median(values)
            goal = ' (goal >= 99 %, p99 < 1 ms)' if layout.startswith('default') else ''
            latency = latencies[layout, priority][values.index(median)]
            print(f'realtime at 1 kHz, {scheduling}, {layout}: {median:.2f} % of steps with a '
                  f'fresh command (median of {REALTIME_ROUNDS} runs, range {min(values):.2f} '
                  f'to {max(values):.2f} %){goal}, counted from the first command; the '
                  f'median run: latency {latency}; skipped ahead '
                  f'{sum(skips[layout, priority])} times in all runs')
        print(f'  ceiling: ping-pong (LoopExecutor, timer slack, same scheduling) paced at '
              f'1 kHz, round trips back within 1 ms: {statistics.median(ceilings[priority]):.2f}'
              f" %; host noise: a lone thread's 1 ms wake-ups over 0.5 ms late: "
              f'{statistics.median(noise[priority]):.2f} %')


if __name__ == '__main__':
    main()
