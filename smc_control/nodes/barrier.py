"""
The lockstep barrier: who must answer each step, and waiting until they have.

A step is answered by the active controller's command; when the run is
recorded, also by its internals (if it publishes any) and by the reference,
so that the bag is complete.  Controllers out of the loop are inactive
(``nodes.managed``) and answer nothing.  The reference silent for
``PEER_TIMEOUT`` is no longer waited for; the active controller silent for
``peer_timeout`` ends the run.  With a recorder in the run
(``wait_for_recorder``), the plant starts once the recorder subscribes to
the loop's topics and publishes its progress (which it does once those
subscriptions have matched their publishers), and never runs more than
``RECORDER_WINDOW`` steps ahead of the newest state the recorder says it
has (``RECORDER_PROGRESS``), so that no queue on the way overflows and the
recorder keeps every message.
The peers' writers, before their first message, wait until they reach the
recorder (``wait_to_reach_recorder``).
"""

import time

from rclpy.qos import DurabilityPolicy

from .endpoints import relative
from ..bag import contract

#: wall seconds after which a silent reference is no longer waited for
PEER_TIMEOUT = 2.0
#: wall seconds between graph queries for the peers' topics (a query costs more than a step)
GRAPH_CHECK_PERIOD = 0.25
#: wall seconds between repeats of a step's state for a peer that missed it
NUDGE_PERIOD = 0.5
#: the recorder's node name, and the topic where it says which state it has received last
RECORDER = 'recorder'
RECORDER_PROGRESS = f'/{RECORDER}/progress'
#: steps a lockstep plant may run ahead of its recorder: below the topics' depth of 100
RECORDER_WINDOW = 50
#: wall seconds a peer's writer waits, before its first message, to reach the recorder (its
#: side of a match can come seconds after the recorder's on a loaded host; a lockstep plant
#: waits for the peer meanwhile)
DELIVERY_WAIT = 5.0


def reaches_recorder(node, publisher) -> bool:
    """
    Whether ``publisher`` (volatile) has matched every reader the graph shows.

    The recorder's among them, when a recorder is in the graph: a reader
    matches its writers on its side and on theirs independently, and the
    recorder's readiness (``recorder_node``) sees only its side.
    """
    # a reader that asks for transient local never matches a volatile writer: not waited for
    readers = [info for info in node.get_subscriptions_info_by_topic(publisher.topic_name)
               if info.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]
    if publisher.get_subscription_count() < len(readers):
        return False
    return RECORDER not in node.get_node_names() or any(
        info.node_name == RECORDER for info in readers)


def wait_to_reach_recorder(node, publishers) -> None:
    """Wait up to DELIVERY_WAIT until every one of ``publishers`` reaches the recorder."""
    deadline = time.monotonic() + DELIVERY_WAIT
    while not all(reaches_recorder(node, pub) for pub in publishers):
        if time.monotonic() > deadline:
            node.get_logger().warn('the recorder has not matched this node yet: its bag may '
                                   'miss the first messages')
            return
        time.sleep(0.005)  # matching happens in the DDS threads: nothing to spin


class PeerTimeout(RuntimeError):
    """In lockstep, a peer the loop needs stayed silent for ``peer_timeout``."""


class StepBarrier:
    """The answers to the current step, from controllers and the reference node."""

    def __init__(self, node, stateful, recording: bool, run: dict):
        """
        Track answers for ``node``.

        ``stateful`` names the controllers known to publish internals; ``run``
        the run parameters (``peer_timeout`` is read from it when needed).
        """
        self.node = node
        self.stateful = set(stateful)
        self.recording = recording
        self.run = run
        self.replies = {}
        #: the last step whose reference point was recorded
        self.reference_seen = -1
        self._graph_checked = -1.0
        self._reference_live = False
        #: the newest step the recorder says it has received
        self.recorded = -1

    def new_step(self) -> None:
        """Forget the answers to the previous step (its state was just published)."""
        self.replies = {}

    def heard(self, name: str, what: str) -> None:
        """Note that controller ``name`` sent its ``'commands'`` or its ``'state'``."""
        self.replies.setdefault(name, set()).add(what)

    def answered(self, name: str) -> bool:
        """Whether ``name`` answered this step: command, and internals it sends if recording."""
        if name == 'none':  # the passive plant: nobody answers
            return True
        needed = {'commands', 'state'} if self.recording and name in self.stateful \
            else {'commands'}
        return needed <= self.replies.get(name, set())

    def _check_graph(self, active: str) -> None:
        """When recording, learn whether the active controller and the reference publish."""
        now = time.monotonic()
        if not self.recording or now - self._graph_checked <= GRAPH_CHECK_PERIOD:
            return

        def count(topic):
            return self.node.count_publishers(relative(topic))
        if active not in self.stateful | {'none'} and count(contract.state_topic(active)) > 0:
            self.stateful.add(active)
        self._reference_live = count(contract.REFERENCE) > 0
        self._graph_checked = now

    def _done(self, active, wait_reference, step) -> bool:
        if wait_reference and self.reference_seen < step:
            return False
        return self.answered(active)

    def wait(self, executor, step: int, active: str, nudge, stopped) -> None:
        """
        Serve callbacks until step ``step`` is answered, or raise :class:`PeerTimeout`.

        ``nudge()`` publishes the step's state again; ``stopped()`` ends the wait early.
        """
        self._check_graph(active)
        wait_reference = self.recording and self._reference_live
        logger = self.node.get_logger()
        start = nudged = time.monotonic()
        warned = False
        while not stopped() and not self._done(active, wait_reference, step):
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

    def keep_pace_with_recorder(self, executor, step: int, stopped) -> None:
        """Serve callbacks until the recorder is within RECORDER_WINDOW steps of ``step``."""
        start = time.monotonic()
        while not stopped() and self.recorded < step - RECORDER_WINDOW:
            executor.spin_once(timeout_sec=0.05)
            waited = time.monotonic() - start
            if waited > self.run['peer_timeout']:
                raise PeerTimeout(f'the recorder has said nothing past step {self.recorded} '
                                  f'for {waited:.1f} s (peer_timeout)')

    def recorder_missing(self, topics) -> list:
        """
        Say what the recorder lacks: subscriptions to ``topics``, or its readiness.

        A topic without a publisher has nothing to record (a controller's
        plain or stamped commands: it sends one of them).
        """
        node = self.node
        missing = [f'the recorder on {topic}' for topic in topics
                   if node.count_publishers(relative(topic)) and not any(
                       info.node_name == RECORDER
                       for info in node.get_subscriptions_info_by_topic(relative(topic)))]
        # published once all are matched
        if node.count_publishers(relative(RECORDER_PROGRESS)) == 0:
            missing.append(f'the recorder matched to the loop ({RECORDER_PROGRESS})')
        return missing

    def wait_for_discovery(self, executor, active: str, commanded, activatable, stopped,
                           recorder_topics=None) -> None:
        """
        Wait until the active controller and the reference are discovered.

        ``commanded()`` says whether the active controller's commands, plain
        or stamped, have a publisher; ``activatable()`` whether its lifecycle
        service is discovered (true for a plain node, which has none);
        ``recorder_topics``, when given, must each have the recorder as a subscriber.
        """
        node = self.node
        start = time.monotonic()
        while not stopped():
            missing = [what for what, ready in (
                (f'a publisher of {contract.commands_topic(active)} or '
                 f'{contract.joint_commands_topic(active)}',
                 commanded()),
                (f'the lifecycle service of {active}', activatable()),
                (f'a publisher of {contract.REFERENCE}',
                 node.count_publishers(relative(contract.REFERENCE)) > 0),
                (f'a subscriber of {contract.JOINT_STATES}',
                 node.count_subscribers(relative(contract.JOINT_STATES)) > 0),
                (f'a subscriber of {contract.CLOCK}',
                 node.count_subscribers(relative(contract.CLOCK)) > 0),
                ) if not ready]
            if recorder_topics is not None:
                missing += self.recorder_missing(recorder_topics)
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
