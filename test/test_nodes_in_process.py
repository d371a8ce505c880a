"""In-process nodes over real DDS: the loop executor, and the controller node's decoding."""

import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import new_domain
from smc_control.nodes.endpoints import publisher, subscription
from smc_control.nodes.executor import LoopExecutor
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros


def spin_until(executor, predicate, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, 'timed out'
        executor.spin_once(timeout_sec=0.05)


def round_trip(executor, served, client, topic, value):
    """Subscribe on ``served`` now, publish ``value`` from ``client``; spin until it is in."""
    got = []
    subscription(served, Float64MultiArray, topic, lambda m: got.append(m.data[0]))
    pub = publisher(client, Float64MultiArray, topic)
    spin_until(executor, lambda: pub.get_subscription_count() > 0)
    pub.publish(Float64MultiArray(data=[value]))
    spin_until(executor, lambda: got == [value])


def test_loop_executor_serves_subscriptions_services_and_new_entities():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=new_domain())
    served = Node('served', context=context)
    served.declare_parameter('gain', 1.0)
    client = Node('client', context=context)
    loop = LoopExecutor(context=context)
    loop.add_node(served)
    stock = SingleThreadedExecutor(context=context)
    stock.add_node(client)
    try:
        got = []
        subscription(served, Float64MultiArray, '/first', lambda m: got.append(list(m.data)))
        pub = publisher(client, Float64MultiArray, '/first')
        spin_until(loop, lambda: pub.get_subscription_count() > 0)
        for k in range(50):
            pub.publish(Float64MultiArray(data=[float(k)]))
        spin_until(loop, lambda: len(got) == 50)
        assert got == [[float(k)] for k in range(50)]  # all of them, in order

        # a subscription created after the loop started spinning is picked up
        round_trip(loop, served, client, '/later', 7.0)

        # the parameter services are served while the loop spins
        from rcl_interfaces.srv import SetParameters
        set_client = client.create_client(SetParameters, '/served/set_parameters')
        spin_until(loop, lambda: set_client.service_is_ready())
        future = set_client.call_async(SetParameters.Request(
            parameters=[Parameter('gain', value=2.5).to_parameter_msg()]))
        deadline = time.monotonic() + 30.0
        while not future.done():
            assert time.monotonic() < deadline, 'service not served'
            loop.spin_once(timeout_sec=0.01)
            stock.spin_once(timeout_sec=0.01)
        assert future.result().results[0].successful
        assert served.get_parameter('gain').value == 2.5
    finally:
        loop.shutdown()
        stock.shutdown()
        served.destroy_node()
        client.destroy_node()
        rclpy.shutdown(context=context)


def test_controller_node_reads_other_layouts_and_joint_orders():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from smc_control.nodes.controller_node import ControllerNode
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=new_domain())
    node = ControllerNode('arm', 'smc', context=context)
    try:
        # configured at start, inactive: a state is not even decoded, references are held
        assert node._state_machine.current_state[1] == 'inactive'
        node._on_state(b'\x00\x01\x00\x00')
        node._on_reference(b'\x00\x01\x00\x00')
        assert not node.states and len(node._held_references) == 1
        node.trigger_activate()
        assert node._state_machine.current_state[1] == 'active'
        assert not node._held_references and not node.states  # the held bytes were no point
        state = JointState(name=['joint2', 'joint1'], position=[0.2, 0.1],
                           velocity=[0.4, 0.3], effort=[0.0, 0.0])
        state.header.stamp.nanosec = 1_000_000
        node._on_state(serialize_message(state))  # rclpy's bytes: the full deserializer
        assert node.states[1_000_000].tolist() == [0.1, 0.2, 0.3, 0.4]
        reference = JointTrajectory(joint_names=['joint2', 'joint1'], points=[
            JointTrajectoryPoint(positions=[2.0, 1.0], velocities=[4.0, 3.0],
                                 accelerations=[6.0, 5.0])])
        reference.header.stamp.nanosec = 2_000_000
        node._on_reference(serialize_message(reference))
        point = node.references[2_000_000]
        assert [point.position.tolist(), point.velocity.tolist(),
                point.acceleration.tolist()] == [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]
        # other joints, and bytes that are no message, are skipped
        node._on_state(serialize_message(JointState(name=['a', 'b'], position=[0.0, 0.0],
                                                    velocity=[0.0, 0.0])))
        node._on_state(b'\x00\x01\x00\x00\x05\x00\x00\x00')
        assert list(node.states) == [1_000_000]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_a_controller_for_a_plant_that_does_not_manage_it_starts_active():
    from rclpy.parameter import Parameter
    from smc_control.nodes.controller_node import ControllerNode
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=new_domain())
    node = ControllerNode('arm', 'rbf_smc', context=context,
                          parameter_overrides=[Parameter('autostart', value=True)])
    try:
        assert node._state_machine.current_state[1] == 'active' and node.controller.in_loop
        node.trigger_deactivate()
        assert not node.controller.in_loop
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_loop_executor_falls_back_to_the_stock_one_on_another_rclpy(monkeypatch):
    from smc_control.nodes import executor
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=new_domain())
    warnings = []

    class Log:
        warning = warnings.append
    try:
        assert type(executor.loop_executor(Log, context=context)) is LoopExecutor
        assert warnings == []
        monkeypatch.setattr(executor, 'rclpy_version', lambda: '7.0.0')
        stock = executor.loop_executor(Log, context=context)
        assert type(stock) is SingleThreadedExecutor
        assert len(warnings) == 1 and 'rclpy 7.0.0 is installed' in warnings[0]
        monkeypatch.setattr(executor, 'rclpy_version', lambda: executor.WRITTEN_FOR)
        monkeypatch.setattr(executor, '_MESSAGE_ONLY', None)
        assert type(executor.loop_executor(Log, context=context)) is SingleThreadedExecutor
        assert len(warnings) == 2 and 'lacks what LoopExecutor uses' in warnings[1]
        # the nodes run on the fallback as they do on the loop executor
        node = Node('fallback', context=context)
        stock.add_node(node)
        round_trip(stock, node, node, '/fallback', 3.0)
    finally:
        rclpy.shutdown(context=context)


def test_the_recorder_gives_a_state_the_effort_of_the_next_only_when_it_is_the_next_step():
    # issue 24: a recorder that lost a state attached the effort of a later step to the one
    # before the loss; now that state is left out (and counted), not recorded wrongly
    from types import SimpleNamespace
    from sensor_msgs.msg import JointState
    from smc_control.bag import contract
    from smc_control.nodes.recorder_node import _period_ns, RecorderNode

    def state(ns):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        return msg
    assert _period_ns('params: {"/**": {ros__parameters: {rate: 1000.0}}}') == 1_000_000
    assert _period_ns('not: [a run config') is None
    recorder = SimpleNamespace(period_ns=contract.step_ns(1, 1e-3), shortest_gap=None)
    step = RecorderNode._next_step
    assert step(recorder, state(contract.step_ns(6, 1e-3)), state(contract.step_ns(7, 1e-3)))
    assert not step(recorder, state(contract.step_ns(6, 1e-3)), state(contract.step_ns(8, 1e-3)))
    guessing = SimpleNamespace(period_ns=None, shortest_gap=None)  # before /run_config
    assert step(guessing, state(0), state(2_000_000))
    assert step(guessing, state(2_000_000), state(3_000_000))
    assert not step(guessing, state(3_000_000), state(5_000_000))


@pytest.fixture
def graph():
    """Give a context on a domain of its own and an executor; destroy the nodes added after."""
    from types import SimpleNamespace
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=new_domain())
    executor = SingleThreadedExecutor(context=context)
    nodes = []

    def add(node):
        executor.add_node(node)
        nodes.append(node)
        return node
    yield SimpleNamespace(context=context, executor=executor, add=add)
    for node in nodes:
        getattr(node, 'close', lambda: None)()
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    rclpy.shutdown(context=context)


def recorder_in(graph, bag):
    """Add a recorder node writing to ``bag`` to ``graph``."""
    from smc_control.nodes.recorder_node import RecorderNode
    return graph.add(RecorderNode(context=graph.context, parameter_overrides=[
        Parameter('bag', value=str(bag))]))


def test_the_recorder_offers_its_progress_only_once_its_loop_subscriptions_have_matched(
        graph, tmp_path):
    # a lockstep plant waiting for a recorder starts when /recorder/progress appears: seeing the
    # recorder subscribed was not enough (the reference node's publisher matched it ~20 steps
    # late, and the bag lacked the first points)
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from smc_control.bag import contract
    from smc_control.nodes.barrier import RECORDER_PROGRESS
    from trajectory_msgs.msg import JointTrajectory
    recorder = recorder_in(graph, tmp_path / 'bag')
    peer, executor = graph.add(Node('peer', context=graph.context)), graph.executor
    # the plant subscribes to every controller's commands: topics with no publisher
    for name in ('smc', 'rbf_smc'):
        subscription(peer, Float64MultiArray, contract.commands_topic(name), lambda m: None)
    publishers = [publisher(peer, JointState, contract.JOINT_STATES),
                  publisher(peer, Clock, contract.CLOCK)]
    wanted = {contract.JOINT_STATES, contract.CLOCK, contract.commands_topic('rbf_smc')}
    spin_until(executor, lambda: wanted <= set(recorder.subscribed))
    spin_until(executor, lambda: all(p.get_subscription_count() for p in publishers))
    for _ in range(20):  # no reference publisher, no controller: not ready
        executor.spin_once(timeout_sec=0.02)
    assert recorder.progress_pub is None and peer.count_publishers(RECORDER_PROGRESS) == 0
    publishers.append(publisher(peer, JointTrajectory, contract.REFERENCE))
    spin_until(executor, lambda: contract.REFERENCE in recorder.subscribed)
    for _ in range(20):
        executor.spin_once(timeout_sec=0.02)
    assert recorder.progress_pub is None  # still no controller publishing commands
    publishers.append(publisher(peer, Float64MultiArray, contract.commands_topic('smc')))
    spin_until(executor, lambda: peer.count_publishers(RECORDER_PROGRESS) == 1)
    # every loop subscription had matched its publisher when the progress appeared
    assert all(recorder.subscribed[topic].get_publisher_count() == 1 for topic in (
        contract.JOINT_STATES, contract.CLOCK, contract.REFERENCE,
        contract.commands_topic('smc')))


def test_a_writer_reaches_the_recorder_once_its_reader_is_matched_on_the_writer_side(graph):
    # a controller activated, or the reference's first tick, waits for this: the recorder's
    # readiness sees only its own side of each match (its bag lacked the first 31 commands
    # of a run once)
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from smc_control.bag import contract
    from smc_control.nodes.barrier import reaches_recorder, RECORDER
    controller, recorder, stranger = (graph.add(Node(name, context=graph.context))
                                      for name in ('smc', RECORDER, 'stranger'))
    topic = contract.commands_topic('smc')
    commands = publisher(controller, Float64MultiArray, topic)
    spin_until(graph.executor, lambda: RECORDER in controller.get_node_names())
    assert not reaches_recorder(controller, commands)  # a recorder, not yet subscribed
    # a reader whose QoS cannot match (it asks for transient local) is not waited for
    subscription(stranger, Float64MultiArray, topic, lambda m: None,
                 QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    subscription(recorder, Float64MultiArray, topic, lambda m: None)
    spin_until(graph.executor, lambda: reaches_recorder(controller, commands))
    assert commands.get_subscription_count() == 1


def test_the_recorder_keeps_the_first_of_a_repeated_state_or_point(graph, tmp_path):
    # a lockstep plant nudging a stalled step sends its state again, and the reference node
    # its points: the recorder took a repeated state for a lost one (and warned of a state
    # "not recorded") and wrote repeated points twice
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from sensor_msgs.msg import JointState
    from smc_control.bag import contract, fixed
    from trajectory_msgs.msg import JointTrajectory
    recorder = recorder_in(graph, tmp_path / 'bag')
    peer, executor = graph.add(Node('peer', context=graph.context)), graph.executor
    states = publisher(peer, JointState, contract.JOINT_STATES)
    points = publisher(peer, JointTrajectory, contract.REFERENCE)
    names = ['joint1', 'joint2']
    state, reference = fixed.joint_states(names), fixed.reference(names)
    topics = {contract.JOINT_STATES, contract.REFERENCE}
    spin_until(executor, lambda: topics <= set(recorder.subscribed))
    spin_until(executor, lambda: states.get_subscription_count()
               and points.get_subscription_count())
    for k in (0, 1, 1, 2):
        t_ns = contract.step_ns(k, 1e-3)
        states.publish(state.encode(t_ns, [0.1 * k] * 2, [0.0] * 2, [float(k)] * 2))
        points.publish(reference.encode(t_ns, [0.1 * k] * 2, [0.0] * 2, [0.0] * 2))
    spin_until(executor, lambda: sum(recorder.repeated.values()) == 2
               and sum(recorder.kept.values()) == 6)
    recorder.close()
    assert recorder.unattributed == 0
    assert 'repeats left out' in recorder.counts()
    stamps = {}
    (name,) = [n.name for n in (tmp_path / 'bag').iterdir() if n.suffix == '.mcap']
    with open(tmp_path / 'bag' / name, 'rb') as stream:  # an independent reader
        for _, channel, _, decoded in make_reader(
                stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            stamps.setdefault(channel.topic, []).append(decoded.header.stamp.nanosec)
    assert stamps[contract.JOINT_STATES] == [0, 1_000_000, 2_000_000]
    assert stamps[contract.REFERENCE] == [0, 1_000_000, 2_000_000]


def test_the_recorder_writes_a_stamped_command_once_its_state_is_in(graph, tmp_path):
    # a recorder behind the loop receives a controller's answers before the states they
    # answer (one queue a topic); each is recorded on */commands, at its state's stamp, in
    # the state's joint order, once; one whose state never comes, or with strange joints,
    # is rejected
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from sensor_msgs.msg import JointState
    from smc_control.bag import contract, fixed
    recorder = recorder_in(graph, tmp_path / 'bag')
    peer, executor = graph.add(Node('peer', context=graph.context)), graph.executor
    states = publisher(peer, JointState, contract.JOINT_STATES)
    answers = publisher(peer, JointState, contract.joint_commands_topic('mine'))
    names = ['joint1', 'joint2']
    state, command = fixed.joint_states(names), fixed.joint_commands(names[::-1])
    topics = {contract.JOINT_STATES, contract.joint_commands_topic('mine')}
    spin_until(executor, lambda: topics <= set(recorder.subscribed))
    spin_until(executor, lambda: states.get_subscription_count()
               and answers.get_subscription_count())
    stranger = JointState(name=['joint1', 'elbow'], effort=[1.0, 1.0])
    for k in (0, 1, 1, 2, 3):  # step 1 resent; step 3's state never comes
        answers.publish(command.encode(contract.step_ns(k, 1e-3), [-float(k), float(k)]))
    answers.publish(stranger)
    spin_until(executor, lambda: len(recorder.early) == 6)
    for k in (0, 1, 2):
        states.publish(state.encode(contract.step_ns(k, 1e-3), [0.0] * 2, [0.0] * 2, [0.0] * 2))
    spin_until(executor, lambda: len(recorder.early) == 1)  # step 3's: still waiting
    recorder.close()
    assert recorder.rejects.counts == {contract.joint_commands_topic('mine'): 2}
    recorded = []
    (name,) = [n.name for n in (tmp_path / 'bag').iterdir() if n.suffix == '.mcap']
    with open(tmp_path / 'bag' / name, 'rb') as stream:  # an independent reader
        for _, channel, message, decoded in make_reader(
                stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic == '/mine/commands':
                recorded.append((message.log_time, list(decoded.data)))
    assert recorded == [(contract.step_ns(k, 1e-3), [float(k), -float(k)]) for k in (0, 1, 2)]


class SlowLifecycle:
    """
    A node serving the lifecycle services, whose first ChangeState answer comes too late.

    A discovered service whose answer's path is still matching loses that
    answer: to its client this is the same as an answer that never comes in
    time.  ``applies_first``: whether that first request still takes effect.
    """

    def __init__(self, context, applies_first: bool):
        """Serve /slow/change_state and /slow/get_state on their own threads."""
        import threading
        from lifecycle_msgs.srv import ChangeState, GetState
        from rclpy.callback_groups import ReentrantCallbackGroup
        from rclpy.executors import MultiThreadedExecutor
        self.node = Node('slow', context=context)
        self.state, self.requests, self.applies_first = 'inactive', 0, applies_first
        self.release, self.answered = threading.Event(), threading.Event()
        group = ReentrantCallbackGroup()
        self.node.create_service(ChangeState, '/slow/change_state', self._change,
                                 callback_group=group)
        self.node.create_service(GetState, '/slow/get_state', self._get, callback_group=group)
        self.executor = MultiThreadedExecutor(num_threads=3, context=context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _change(self, request, response):
        self.requests += 1
        first = self.requests == 1
        if not first or self.applies_first:
            self.state = 'active'
        if first:  # held past the client's whole timeout: to it, this answer is lost
            self.release.wait(timeout=60.0)
            self.answered.set()
        response.success = True
        return response

    def _get(self, request, response):
        response.current_state.label = self.state
        return response

    def close(self):
        self.release.set()
        self.answered.wait(timeout=10.0)  # the held answer goes out before the node goes
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.mark.parametrize('applies_first, requests', [(True, 1), (False, 2)])
def test_a_lost_lifecycle_answer_is_asked_again_or_found_done(applies_first, requests):
    from smc_control.nodes import managed
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=new_domain())
    slow = SlowLifecycle(context, applies_first)
    plant = Node('plant', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(plant)
    try:
        manager = managed.ControllerManager(plant, own=['slow'])
        spin_until(executor, lambda: manager.ready('slow'))
        start = time.monotonic()
        # the first answer never comes within the timeout: found done, or asked again
        assert manager.change(executor, 'slow', 'activate', 10.0) == (True, '')
        assert time.monotonic() - start < 3 * managed.ATTEMPT + 2.0
        assert slow.state == 'active' and manager.active == {'slow'}
        assert slow.requests == requests
    finally:
        slow.close()
        executor.shutdown()
        plant.destroy_node()
        context.try_shutdown()


def test_a_nudges_copied_internals_are_not_recorded_at_the_next_step(graph, tmp_path):
    # a controller answers a state the plant sent again (a nudge) with copies of its command
    # and its internals; the internals have no stamp, and a fresh-clone run recorded the copy
    # at the step in which it arrived, beside that step's own
    from rosbags.highlevel import AnyReader
    from smc_control.bag import fixed
    from smc_control.nodes.plant_node import PlantNode
    bag = tmp_path / 'nudged'
    plant = graph.add(PlantNode('arm', context=graph.context, parameter_overrides=[
        Parameter('bag', value=str(bag)), Parameter('mode', value='lockstep')]))
    commands = fixed.joint_commands(plant.actuated)
    internals = fixed.float_array(2)

    def answer(step, values):
        plant._on_joint_command('smc', commands.encode(step * 1_000_000, values))
        plant._on_controller_state('smc', internals.encode(None, values))

    plant.step = 0
    answer(0, [1.0, 2.0])
    plant.step = 1
    answer(0, [1.0, 2.0])  # the copies, after the plant went on to step 1
    answer(1, [3.0, 4.0])
    plant.step = 2
    answer(2, [3.0, 4.0])  # the same internals as the step before, legitimately: kept
    plant.close()
    with AnyReader([bag]) as reader:
        recorded = [(t, list(reader.deserialize(raw, c.msgtype).data))
                    for c, t, raw in reader.messages() if c.topic == '/smc/state']
    assert recorded == [(0, [1.0, 2.0]), (1_000_000, [3.0, 4.0]), (2_000_000, [3.0, 4.0])]
