"""
The loop's executor: rclpy's SingleThreadedExecutor with a fast path for subscriptions.

On every spin rclpy's executor gathers each node's entities again, builds a
new wait set and runs each callback as a task; at 1 kHz that cost more than
the step itself (profiled: a third of the lockstep step).  ``LoopExecutor``
keeps its entity lists and wait set between spins, rebuilding them when the
executor is woken (rclpy wakes it whenever a node or an entity is added or
removed), and calls subscription callbacks directly.  Whatever else is
ready -- a parameter service request, a timer, a client's response, a task to
resume (a coroutine callback, polled by rclpy's loop once the executor is woken) -- is
still ready after this wait (those are level-triggered) and is handed to the
stock ``spin_once``; waitables (QoS event handlers) get a stock spin every
``WAITABLE_PERIOD`` seconds.  It relies on rclpy's wait-set binding, which
rclpy's own executors use, and on the exact rclpy version in requirements.txt:
:func:`loop_executor` gives it only for that version and when the internals it
uses are there, and otherwise rclpy's own SingleThreadedExecutor, with one
warning.
"""

import importlib.metadata as metadata
import time

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

#: wall seconds between stock spins that serve waitables (QoS event handlers, which only
#: log); each costs about 0.2 ms, which a 1 kHz realtime loop feels as a late step
WAITABLE_PERIOD = 1.0
#: wall seconds between waits that include services, timers and clients: every node has
#: six parameter services, and adding dozens of them to each wait cost more than the
#: loop's own messages; a parameter request waits this long at most
SERVICE_PERIOD = 0.01

#: the rclpy release LoopExecutor was written against (requirements.txt pins it)
WRITTEN_FOR = '7.1.6'

_MESSAGE_ONLY = getattr(getattr(Subscription, 'CallbackType', None), 'MessageOnly', None)


def rclpy_version():
    """Return the installed rclpy's version (the PyPI wheel's, or a ROS install's), or None."""
    try:
        return metadata.version('ros-jazzy-rclpy')
    except metadata.PackageNotFoundError:
        pass
    try:
        import re
        from ament_index_python.packages import get_package_share_directory
        with open(f'{get_package_share_directory("rclpy")}/package.xml') as handle:
            return re.search(r'<version>([^<]+)</version>', handle.read()).group(1)
    except Exception:  # no ament index, no rclpy share: the version is unknown
        return None


def loop_executor(logger=None, **kwargs):
    """
    Return a LoopExecutor, or rclpy's SingleThreadedExecutor if it cannot be trusted here.

    LoopExecutor uses rclpy internals (the executor's guard conditions, the
    subscription's callback type, the positional WaitSet constructor); on any
    rclpy but the one it was written against, or without them, the stock
    executor runs the nodes instead (correct, slower), after one warning.
    """
    version = rclpy_version()
    problem = None if version == WRITTEN_FOR else \
        f'rclpy {version or "of unknown version"} is installed, LoopExecutor was written for ' \
        f'{WRITTEN_FOR}'
    if problem is None:
        try:
            executor = LoopExecutor(**kwargs)
            executor._rebuild()  # builds a WaitSet and reads the guard conditions
            executor._stale = True
            if _MESSAGE_ONLY is None:
                raise AttributeError('Subscription.CallbackType.MessageOnly')
            return executor
        except (AttributeError, TypeError) as error:
            problem = f'rclpy lacks what LoopExecutor uses ({error})'
    import rclpy.logging
    (logger or rclpy.logging.get_logger('smc_control')).warning(
        f'{problem}: running on the stock SingleThreadedExecutor (slower at 1 kHz)')
    return SingleThreadedExecutor(**kwargs)


class LoopExecutor(SingleThreadedExecutor):
    """Serve subscriptions from a kept wait set; hand everything else to rclpy."""

    def __init__(self, **kwargs):
        """Start with no entity lists: the first spin builds them."""
        super().__init__(**kwargs)
        self._stale = True
        self._stock_at = 0.0
        self._services_at = 0.0

    def wake(self) -> None:
        """Wake a waiting spin and rebuild the entity lists (nodes or entities changed)."""
        self._stale = True
        super().wake()

    def _rebuild(self) -> None:
        nodes = self.get_nodes()
        self._subscriptions = [s for node in nodes for s in node.subscriptions]
        self._services = [s for node in nodes for s in node.services]
        self._timers = [t for node in nodes for t in node.timers]
        self._clients = [c for node in nodes for c in node.clients]
        node_guards = [g for node in nodes for g in node.guards]
        # node guard conditions are edge-triggered: only rclpy's own loop handles them right
        self._stock_only = bool(node_guards)
        self._guards = [self._guard, self._sigint_gc]
        self._by_pointer = {s.handle.pointer: s for s in self._subscriptions}
        self._wait_set = _rclpy.WaitSet(len(self._subscriptions), len(self._guards),
                                        len(self._timers), len(self._clients),
                                        len(self._services), 0, self._context.handle)
        self._stale = False

    def spin_once(self, timeout_sec=None) -> None:
        """Wait up to ``timeout_sec`` (None: forever) and serve what is ready."""
        if self._stale:
            self._rebuild()
        now = time.monotonic()
        if self._stock_only or now - self._stock_at > WAITABLE_PERIOD:
            self._stock_at = now
            super().spin_once(0.0 if not self._stock_only else timeout_sec)
            return
        wait_set = self._wait_set
        wait_set.clear_entities()
        for sub in self._subscriptions:
            wait_set.add_subscription(sub.handle)
        if now - self._services_at > SERVICE_PERIOD:
            self._services_at = now
            for srv in self._services:
                wait_set.add_service(srv.handle)
            for tmr in self._timers:
                wait_set.add_timer(tmr.handle)
            for cli in self._clients:
                wait_set.add_client(cli.handle)
        elif timeout_sec is None or timeout_sec < 0 or timeout_sec > SERVICE_PERIOD:
            timeout_sec = SERVICE_PERIOD  # the next wait includes them
        for guard in self._guards:
            wait_set.add_guard_condition(guard.handle)
        limit = WAITABLE_PERIOD - (now - self._stock_at)
        if timeout_sec is None or timeout_sec < 0 or timeout_sec > limit:
            timeout_sec = limit
        wait_set.wait(int(timeout_sec * 1e9))
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        for pointer in wait_set.get_ready_entities('subscription'):
            sub = self._by_pointer.get(pointer)
            if sub is None:
                continue
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is not None:
                if sub._callback_type is _MESSAGE_ONLY:
                    sub.callback(taken[0])
                else:
                    sub.callback(*taken)
        # a guard condition: the executor was woken, a task created (a coroutine service
        # callback resumes when the stock loop polls its task)
        if (wait_set.get_ready_entities('service') or wait_set.get_ready_entities('timer')
                or wait_set.get_ready_entities('client')
                or wait_set.get_ready_entities('guard_condition')):
            super().spin_once(0.0)
