"""
Managed controllers, the plant's side: activate and deactivate them as a swap needs.

The package's controllers are ``rclpy.lifecycle`` nodes: configured at start,
inactive (they answer nothing) until the plant activates them.  A swap
activates the new controller and deactivates the old one before the step it
takes effect at, as ros2_control's controller manager does in
``switch_controller``.  A controller is managed when its node offers the
lifecycle services (it publishes ``/<name>/transition_event``, or is one of the
package's own); a plain node that publishes efforts is routed to as before.
Requests name their transition by label: a label the node's current state has
no transition for is answered ``success: false``, never raised.
"""

import time
from typing import Iterable, Tuple

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

from .endpoints import relative

#: wall seconds between waits for a transition's answer
_POLL = 0.01
#: wall seconds a request waits for its answer before it is asked again
ATTEMPT = 2.0


def call(executor, client, request, timeout: float):
    """Send ``request`` and serve ``executor`` until its answer, or None after ``timeout``."""
    future = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=_POLL)
    if not future.done():
        client.remove_pending_request(future)
        return None
    return future.result()


def transition_event_topic(name: str) -> str:
    """
    Return the topic a lifecycle node named ``name`` announces its transitions on.

    Relative, as the lifecycle services: a plant and its controllers share a namespace.
    """
    return f'/{name}/transition_event'


class ControllerManager:
    """The lifecycle clients of one plant: one ChangeState and GetState client per controller."""

    def __init__(self, node, own: Iterable[str]):
        """Serve ``node``; ``own`` names the controllers known to be managed (the package's)."""
        self.node = node
        self.own = set(own)
        self.active = set()  # the controllers this plant has activated
        #: controller -> lifecycle state label, as the plant's transitions or its own said it
        self.lifecycle = {}
        #: the controllers in a transition the plant asked for (their events are its own)
        self.changing = set()
        self._clients = {}

    def managed(self, name: str) -> bool:
        """Whether controller ``name`` is a lifecycle node."""
        return name in self.own or \
            self.node.count_publishers(relative(transition_event_topic(name))) > 0

    def _client(self, name: str, kind):
        key = (name, kind)
        if key not in self._clients:
            suffix = 'change_state' if kind is ChangeState else 'get_state'
            self._clients[key] = self.node.create_client(kind, f'{name}/{suffix}')
        return self._clients[key]

    def ready(self, name: str) -> bool:
        """Whether ``name``'s lifecycle service is discovered."""
        return self._client(name, ChangeState).service_is_ready()

    def state(self, executor, name: str, timeout: float) -> str:
        """Return the lifecycle state label of ``name``, or '' when it does not answer."""
        answer = call(executor, self._client(name, GetState), GetState.Request(), timeout)
        return '' if answer is None else answer.current_state.label

    def change(self, executor, name: str, label: str, timeout: float) -> Tuple[bool, str]:
        """
        Take ``name`` through the transition ``label`` ('activate' or 'deactivate').

        Return (whether it is now in the goal state, why not).  A node already
        there counts as done, as the plant may not be the one that put it there.
        A request not answered within ``ATTEMPT`` seconds is followed by a
        question of the node's state, and asked again unless the node is there,
        until ``timeout``.
        """
        self.changing.add(name)
        try:
            return self._change(executor, name, label, timeout)
        finally:
            self.changing.discard(name)

    def _change(self, executor, name: str, label: str, timeout: float) -> Tuple[bool, str]:
        goal = 'active' if label == 'activate' else 'inactive'
        client = self._client(name, ChangeState)
        if not client.service_is_ready() and not client.wait_for_service(timeout_sec=timeout):
            return False, f'{name} offers no lifecycle service'
        deadline = time.monotonic() + timeout
        while True:
            remaining = max(deadline - time.monotonic(), 0.0)
            answer = call(executor, client,
                          ChangeState.Request(transition=Transition(label=label)),
                          min(ATTEMPT, remaining))
            if answer is not None:
                break
            # a service that is discovered may still be matching its answer's path: the
            # request, or its answer, is then lost. Done if the node got there; else ask again
            if self.state(executor, name, min(ATTEMPT, remaining)) == goal:
                return self._reached(name, goal)
            if time.monotonic() >= deadline:
                return False, f'{name} did not answer its {label} request in {timeout:g} s'
        if not answer.success and self.state(executor, name, timeout) != goal:
            return False, f'{name} refused to {label}'
        return self._reached(name, goal)

    def _reached(self, name: str, goal: str) -> Tuple[bool, str]:
        """Note that ``name`` is in state ``goal``; return change()'s success."""
        self.lifecycle[name] = goal
        if goal == 'active':
            self.active.add(name)
        else:
            self.active.discard(name)
        return True, ''
