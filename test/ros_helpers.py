"""Helpers for tests that start real ROS 2 processes talking over DDS on localhost."""

import itertools
import os
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
_domains = itertools.count(1)


#: domain ids per pytest-xdist worker: up to four workers below Fast DDS's limit of 232
DOMAINS_PER_WORKER = 50


def new_domain() -> int:
    """Return a ROS_DOMAIN_ID no other test of this session uses (each worker has its own)."""
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:]
    block = int(worker) % 4 if worker.isdigit() else 0
    return 10 + DOMAINS_PER_WORKER * block + (os.getpid() * 7 + next(_domains)) % \
        DOMAINS_PER_WORKER


def ros_env(domain: int) -> dict:
    """Environment of a ROS process: localhost discovery only, its own domain."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    return env


class Processes:
    """Start executables and make sure every one is gone at the end of the test."""

    def __init__(self, tmp_path, domain):
        """Log each process's output under ``tmp_path``."""
        self.tmp_path = tmp_path
        self.domain = domain
        self.started = []

    def start(self, name, *args, preexec_fn=None):
        """Start an installed executable (``arm_sim``, ``controller``...)."""
        log = open(self.tmp_path / f'{name}-{len(self.started)}.log', 'w+')
        proc = subprocess.Popen([os.path.join(BIN, name), *args], stdout=log,
                                stderr=subprocess.STDOUT, env=ros_env(self.domain), cwd=ROOT,
                                preexec_fn=preexec_fn)
        proc.log = log
        self.started.append(proc)
        return proc

    @staticmethod
    def output(proc) -> str:
        """Everything the process printed so far."""
        proc.log.flush()
        proc.log.seek(0)
        return proc.log.read()

    def wait(self, proc, timeout=120.0) -> int:
        """Wait for ``proc`` to exit; fail the test (with its output) on timeout."""
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f'process did not exit in {timeout} s:\n{self.output(proc)}')

    def stop_all(self):
        """SIGINT, then SIGKILL, every process still running."""
        for proc in self.started:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for proc in self.started:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            proc.log.close()


def call_service(watcher, proc, service_type, name, request, timeout=60.0):
    """Call service ``name`` from ``watcher``'s node; fail if ``proc`` exits first."""
    client = watcher.node.create_client(service_type, name)
    watcher.spin_until(client.service_is_ready, proc, timeout, what=f'the service {name}')
    future = client.call_async(request)
    watcher.spin_until(future.done, proc, timeout, what=f'the answer of {name}')
    return future.result()


def set_parameters(watcher, proc, node, **values):
    """Set parameters of ``node`` over its service; return the first result."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    return call_service(watcher, proc, SetParameters, f'{node}/set_parameters',
                        SetParameters.Request(parameters=[
                            Parameter(name, value=value).to_parameter_msg()
                            for name, value in values.items()])).results[0]


def switch_when_discovered(watcher, name, plant='/arm_sim', timeout=60.0):
    """Swap ``plant`` to controller ``name``, asking again until the plant has discovered it."""
    from smc_control.nodes.switch import set_controller
    deadline = time.monotonic() + timeout
    while True:
        ok, why = set_controller(watcher.node, plant, name, executor=watcher.executor)
        if ok or time.monotonic() > deadline:
            break
    assert ok, why


def seconds_of(stamp) -> float:
    """Return a builtin_interfaces/Time (a header's stamp, a Clock's clock) in seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def wait_until(predicate, timeout=60.0, interval=0.05, what='condition'):
    """Poll ``predicate`` until true; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(interval)
    pytest.fail(f'timed out waiting for {what}')


def record_until(procs, bag, states: int):
    """Start an endless lockstep recording ``arm_sim``; return it after ``states`` steps."""
    from sensor_msgs.msg import JointState
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        seen = watcher.watch(JointState, '/joint_states')
        watcher.spin_until(lambda: len(seen) >= states, sim, what=f'{states} states')
    return sim


class Watcher:
    """A node of the test's own on the processes' domain, collecting what it subscribes to."""

    def __init__(self, domain):
        """Start a private rclpy context and node."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('watcher', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def watch(self, msg_type, topic, qos=1000) -> list:
        """Subscribe ``topic``; return the list its messages are appended to."""
        received = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def spin_until(self, predicate, proc=None, timeout=120.0, what='condition'):
        """Spin until ``predicate()``; fail on timeout or if ``proc`` exits first."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if proc is not None and proc.poll() is not None:
                # what it sent before it exited may still wait in this node's queues
                drained = time.monotonic() + 2.0
                while not predicate() and time.monotonic() < drained:
                    self.executor.spin_once(timeout_sec=0.01)
                if predicate():
                    return
                pytest.fail(f'process exited before {what}')
            if time.monotonic() > deadline:
                pytest.fail(f'timed out waiting for {what}')
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        """Destroy the node and shut its context down."""
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    def __enter__(self):
        """Use as a context manager."""
        return self

    def __exit__(self, *exc):
        """Close on the way out."""
        self.close()
