"""
The controller manager's services, served by the plant node (which owns the loop).

``controller_manager/switch_controller`` and ``controller_manager/list_controllers``
(controller_manager_msgs, relative to the plant's namespace, as ``ros2 control
switch_controllers`` and ``list_controllers`` and rqt_controller_manager call them for
the default manager name).  A switch request is checked as the manager checks it
(``switch_request.plan``) against the lifecycle states the plant knows, then applied by
the loop at the start of the next control step (deactivate, then activate, within that
step, as ``manage_switch`` does); the reply comes once it is applied, or ``ok: false``
with the manager's "Switch controller timed out" when the loop has not reached that step
within the request's ``timeout`` (0: one second).  ``activate_asap`` waits for hardware
interfaces to become ready in ros2_control; a simulated plant's are always ready, so it
changes nothing here.

The loaded controllers are the package's controllers whose node is up and every other
controller the plant has subscribed to (a ``controller`` parameter or ``switch_to`` named
it, and it publishes commands).  A lifecycle node's state is what its ``transition_event``
says, else its ``get_state`` answer; a plain node (no lifecycle) is active while it is in
the loop and inactive otherwise.

The plant also watches every managed controller's ``transition_event``: one taken out of
``active`` from outside while it is in the loop is no longer applied, as ros2_control
stops updating a controller that is no longer active (``plant_node``).
"""

from controller_manager_msgs.msg import ControllerState
from controller_manager_msgs.srv import ListControllers, SwitchController
from lifecycle_msgs.msg import State, TransitionEvent
from lifecycle_msgs.srv import GetState
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future

from . import switch_request, wire
from .endpoints import relative, subscription
from .managed import transition_event_topic

#: the manager's node name: ros2controlcli's and rqt's default ``--controller-manager``
MANAGER = 'controller_manager'
#: wall seconds a list or switch request waits for a controller's get_state answer
STATE_TIMEOUT = 1.0


def _duration_s(duration) -> float:
    return float(duration.sec) + float(duration.nanosec) * 1e-9


class ManagerServices:
    """The services and lifecycle bookkeeping of one plant node."""

    def __init__(self, plant):
        """Create the services on ``plant`` (a ``PlantNode``)."""
        self.plant = plant
        #: controller -> lifecycle state label, as its transitions or get_state said it
        self.lifecycle = plant.manager.lifecycle
        self._watched = set()
        self._state_clients = {}
        # a coroutine callback holds its callback group until it returns: in the node's
        # default (mutually exclusive) group, the plant's own lifecycle clients would wait
        # behind a pending switch, which waits for them
        self.group = ReentrantCallbackGroup()
        plant.create_service(SwitchController, relative(f'{MANAGER}/switch_controller'),
                             self._on_switch, callback_group=self.group)
        plant.create_service(ListControllers, relative(f'{MANAGER}/list_controllers'),
                             self._on_list, callback_group=self.group)

    # lifecycle states ----------------------------------------------------------------------
    def watch(self, name: str) -> None:
        """Follow the transitions of controller ``name`` (a lifecycle node)."""
        if name in self._watched or name in ('', 'none'):
            return
        self._watched.add(name)
        subscription(self.plant, TransitionEvent, transition_event_topic(name),
                     lambda data: self._on_transition(name, data), raw=True)

    def _on_transition(self, name: str, data) -> None:
        msg, _ = wire.take(data, TransitionEvent)  # any node may publish there
        if msg is None:
            return self.plant.rejects(transition_event_topic(name), 'not a TransitionEvent')
        if msg.goal_state.id >= State.TRANSITION_STATE_CONFIGURING:
            return  # a transition state (deactivating...): its primary state follows
        label = msg.goal_state.label
        self.lifecycle[name] = label
        self.plant.lifecycle_changed(name, label)

    def _loaded(self):
        """Return the loaded controllers: (name, managed) pairs."""
        plant = self.plant
        names = []
        for name in plant.controller_names:
            managed = plant.manager.managed(name)
            up = plant.manager.ready(name) if managed else plant._command_publishers(name) > 0
            if up or name == plant.active:
                names.append((name, managed))
        return names

    async def _get_state(self, name: str) -> str:
        """Ask ``name`` its lifecycle state; '' when it does not answer in STATE_TIMEOUT."""
        client = self._state_clients.get(name)
        if client is None:
            client = self._state_clients[name] = self.plant.create_client(
                GetState, relative(f'{name}/get_state'), callback_group=self.group)
        if not client.service_is_ready():
            return ''
        answer = await self._within(client.call_async(GetState.Request()), STATE_TIMEOUT)
        return '' if answer is None else answer.current_state.label

    async def states(self) -> dict:
        """Return each loaded controller's lifecycle state label."""
        plant, states = self.plant, {}
        for name, managed in self._loaded():
            if not managed:
                states[name] = 'active' if name == plant.active else 'inactive'
                continue
            label = self.lifecycle.get(name) or await self._get_state(name)
            if label:
                self.lifecycle.setdefault(name, label)
                states[name] = label
        return states

    def _within(self, future: Future, seconds: float) -> Future:
        """Return a future done with ``future``'s result, or with None after ``seconds``."""
        bounded = Future()
        timer = None

        def finish(value):
            if bounded.done():
                return
            bounded.set_result(value)
            if timer is not None:
                self.plant.destroy_timer(timer)
            # the awaiting task resumes when the executor's own loop polls it: wake it
            if self.plant.executor is not None:
                self.plant.executor.wake()

        timer = self.plant.create_timer(seconds, lambda: finish(None),
                                        callback_group=self.group)
        future.add_done_callback(lambda done: finish(done.result()))
        return bounded

    # services ------------------------------------------------------------------------------
    async def _on_list(self, request, response):
        try:
            return await self._list(response)
        except Exception as error:  # any node on the domain may call: never the run's end
            self.plant.get_logger().error(f'{MANAGER}/list_controllers: {error!r}')
            return ListControllers.Response()

    async def _list(self, response):
        plant = self.plant
        effort = plant.effort_interfaces
        sensed = [f'{joint}/{kind}' for joint in plant.names for kind in ('position', 'velocity')]
        for name, state in (await self.states()).items():
            working = state in ('active', 'inactive')
            response.controller.append(ControllerState(
                name=name, state=state, type=plant.controller_type(name), is_async=False,
                update_rate=min(int(round(plant.config.run['rate'])), 65535),
                claimed_interfaces=effort if state == 'active' else [],
                required_command_interfaces=effort if working else [],
                required_state_interfaces=sensed if working else []))
        return response

    async def _on_switch(self, request, response):
        try:
            return await self._switch(request, response)
        except Exception as error:  # any node on the domain may call: never the run's end
            self.plant.get_logger().error(f'{MANAGER}/switch_controller: {error!r}')
            return SwitchController.Response(ok=False, message=f'not switched: {error}')

    async def _switch(self, request, response):
        plant = self.plant
        states = await self.states()
        result = switch_request.plan(list(request.activate_controllers),
                                     list(request.deactivate_controllers),
                                     request.strictness, states, plant.effort_interfaces)
        if not result.ok:
            plant.get_logger().warn(f'{MANAGER}/switch_controller: {result.message}')
        if not result.ok or result.target is None:
            response.ok, response.message = result.ok, result.message
            return response
        timeout = _duration_s(request.timeout) or switch_request.DEFAULT_TIMEOUT
        done = Future()
        pending = plant.request_switch(result.target, result.strictness == switch_request.STRICT,
                                       done)
        outcome = await self._within(done, timeout)
        if outcome is None:
            plant.cancel_switch(pending)
            outcome = (False, f'Switch controller timed out after {timeout:g} seconds!')
        response.ok, response.message = outcome
        return response
