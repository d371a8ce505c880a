"""
The lockstep barrier: who must answer each step, and waiting until they have.

A step is answered by the active controller's command; when the run is
recorded, also by every other live controller (its command, and its
internals if it publishes any) and by the reference, so that the bag is
complete.  Live means: a publisher is on its topic (checked on the graph at
most every ``GRAPH_CHECK_PERIOD``) and it has not gone silent.  A peer other
than the active controller that stays silent for ``PEER_TIMEOUT`` is no longer
waited for; the active controller silent for ``peer_timeout`` ends the run.
"""

import time

from ..bag import contract

#: a live controller that has not answered for this long (wall s) is no longer waited for
PEER_TIMEOUT = 2.0
#: wall seconds between graph queries for live peers (a query costs more than a step)
GRAPH_CHECK_PERIOD = 0.25
#: wall seconds between repeats of a step's state for a peer that missed it
NUDGE_PERIOD = 0.5


class PeerTimeout(RuntimeError):
    """In lockstep, a peer the loop needs stayed silent for ``peer_timeout``."""


class StepBarrier:
    """The answers to the current step, from controllers and the reference node."""

    def __init__(self, node, controllers, stateful, recording: bool, run: dict):
        """
        Track answers for ``node``.

        ``controllers`` is the node's list of subscribed controllers (it grows);
        ``stateful`` the ones known to publish internals; ``run`` the run
        parameters (``peer_timeout`` is read from it when needed).
        """
        self.node = node
        self.controllers = controllers
        self.stateful = set(stateful)
        self.recording = recording
        self.run = run
        self.replies = {}
        self.silent_since = {}
        #: the last step whose reference point was recorded
        self.reference_seen = -1
        self._graph_checked = -1.0
        self._live, self._reference_live = set(), False

    def new_step(self) -> None:
        """Forget the answers to the previous step (its state was just published)."""
        self.replies = {}

    def heard(self, name: str, what: str) -> None:
        """Note that controller ``name`` sent its ``'commands'`` or its ``'state'``."""
        self.replies.setdefault(name, set()).add(what)
        if what == 'commands':
            self.silent_since.pop(name, None)

    def answered(self, name: str) -> bool:
        """Whether ``name`` answered this step: command, and internals it sends if recording."""
        needed = {'commands', 'state'} if self.recording and name in self.stateful \
            else {'commands'}
        return needed <= self.replies.get(name, set())

    def peers(self, active: str) -> set:
        """Return the controllers to wait for: the active one and, recording, the live ones."""
        if not self.recording:  # without a recording only the active controller's answer matters
            return {active} - {'none'}
        now = time.monotonic()
        if now - self._graph_checked > GRAPH_CHECK_PERIOD:
            count = self.node.count_publishers
            self._live = {name for name in self.controllers
                          if count(contract.commands_topic(name)) > 0}
            self.stateful.update(name for name in self._live if name not in self.stateful
                                 and count(contract.state_topic(name)) > 0)
            self._reference_live = count(contract.REFERENCE) > 0
            self._graph_checked = now
        peers = {name for name in self._live if name not in self.silent_since}
        peers.add(active)
        return peers - {'none'}

    def _done(self, peers, wait_reference, step) -> bool:
        if wait_reference and self.reference_seen < step:
            return False
        return all(self.answered(name) for name in peers)

    def wait(self, executor, step: int, active: str, nudge, stopped) -> None:
        """
        Serve callbacks until step ``step`` is answered, or raise :class:`PeerTimeout`.

        ``nudge()`` publishes the step's state again; ``stopped()`` ends the wait early.
        """
        peers = self.peers(active)
        wait_reference = self.recording and self._reference_live
        logger = self.node.get_logger()
        start = nudged = time.monotonic()
        warned = False
        while not stopped() and not self._done(peers, wait_reference, step):
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            waited = now - start
            if now - nudged > NUDGE_PERIOD:
                # a peer that matched just after the publication missed it, or held it while
                # it was not needed: send it again (controllers answer each stamp once, so
                # this cannot double a command)
                nudge()
                nudged = now
            if waited > PEER_TIMEOUT:
                for name in list(peers):
                    if name != active and not self.answered(name):
                        self.silent_since[name] = step
                        peers.discard(name)
                        logger.warn(f'{name} stopped answering; no longer waited for')
                if wait_reference and self.reference_seen < step:
                    wait_reference = False
                    logger.warn('no reference for this step; not waiting for it')
                if not warned and not self.answered(active):
                    logger.warn(f'waiting for {active} to answer step {step}',
                                throttle_duration_sec=5.0)
                    warned = True
            # a controller killed between its command and its internals answered half
            if waited > self.run['peer_timeout'] and not self.answered(active):
                silent = '' if self.reference_seen >= step or not wait_reference else \
                    '; no reference for this step either'
                raise PeerTimeout(f'{active} has not answered step {step} for '
                                  f'{waited:.1f} s (peer_timeout){silent}')

    def wait_for_discovery(self, executor, active: str, builtin, active_publisher,
                           stopped) -> None:
        """
        Wait until the active controller and the reference are discovered.

        Also until every controller of ``builtin`` has matched the latched
        active-controller topic, so that each knows from the first step
        whether it is in the loop.
        """
        node = self.node
        start = time.monotonic()
        while not stopped():
            # the package's controllers follow the active-controller topic; others need not
            controllers = sum(node.count_publishers(contract.commands_topic(name)) > 0
                              for name in builtin)
            missing = [what for what, ready in (
                (f'a publisher of {contract.commands_topic(active)}',
                 node.count_publishers(contract.commands_topic(active)) > 0),
                (f'a publisher of {contract.REFERENCE}',
                 node.count_publishers(contract.REFERENCE) > 0),
                (f'a subscriber of {contract.JOINT_STATES}',
                 node.count_subscribers(contract.JOINT_STATES) > 0),
                (f'a subscriber of {contract.CLOCK}', node.count_subscribers(contract.CLOCK) > 0),
                ('every controller on the active-controller topic',
                 active_publisher.get_subscription_count() >= controllers)) if not ready]
            if not missing:
                return
            waited = time.monotonic() - start
            if waited > self.run['peer_timeout']:
                raise PeerTimeout(f'no peers after {waited:.1f} s (peer_timeout): missing '
                                  f'{", ".join(missing)}')
            if waited > 5.0:
                node.get_logger().info(f'waiting for {", ".join(missing)}',
                                       throttle_duration_sec=10.0)
            executor.spin_once(timeout_sec=0.05)
