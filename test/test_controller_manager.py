"""
The controller manager's services on the plant, and lifecycle changes made from outside.

The clients send what ros2controlcli sends (ros-controls/ros2_control, jazzy,
``controller_manager/controller_manager_services.py``: ``switch_controllers`` and
``list_controllers``; ``ros2controlcli/verb/switch_controllers.py``): the activate and
deactivate lists, strictness 0 unless ``--strict`` (STRICT) or ``--best-effort``,
``activate_asap`` false, ``timeout`` ``rclpy.duration.Duration(seconds=5.0).to_msg()``
(its ``--switch-timeout`` default), to ``<controller manager>/switch_controller`` with the
default manager name ``controller_manager``.
"""

import re
import signal

from controller_manager_msgs.srv import ListControllers, SwitchController
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
import rclpy.duration
from ros_helpers import call_service, switch_when_discovered, Watcher
from sensor_msgs.msg import JointState
from smc_control.bag.reader import read_run
from smc_control.nodes.endpoints import LATCHED_QOS
from std_msgs.msg import String

pytestmark = pytest.mark.ros


def switch_request(activate=(), deactivate=(), strictness=0, timeout=5.0):
    """Build the request ros2controlcli's switch_controllers verb sends."""
    request = SwitchController.Request()
    request.activate_controllers = list(activate)
    request.deactivate_controllers = list(deactivate)
    request.strictness = strictness
    request.activate_asap = False
    request.timeout = rclpy.duration.Duration(seconds=timeout).to_msg()
    return request


def listed(watcher, sim) -> dict:
    answer = call_service(watcher, sim, ListControllers,
                          '/controller_manager/list_controllers', ListControllers.Request())
    return {c.name: c for c in answer.controller}


def requested_and_applied(log: str):
    """Return the (requested, applied) steps of every switch_controller request the plant took."""
    return [(int(requested), int(applied)) for applied, requested in re.findall(
        r'switch_controller: \S+ -> \S+ at step (\d+) \(requested at step (-?\d+)\)', log)]


def test_switch_and_list_controllers_as_ros2controlcli_calls_them(procs, tmp_path):
    bag = tmp_path / 'bag'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        states = watcher.watch(JointState, '/joint_states')
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        watcher.spin_until(lambda: len(states) > 100, sim, what='the run')
        before = listed(watcher, sim)
        assert before['smc'].state == 'active'
        assert before['smc'].claimed_interfaces == ['joint1/effort', 'joint2/effort']
        assert before['smc'].type == 'smc_control/ArmSMC'
        for name in ('rbf_smc', 'computed_torque', 'backstepping'):
            assert before[name].state == 'inactive' and before[name].claimed_interfaces == []
            assert before[name].required_command_interfaces == ['joint1/effort',
                                                                'joint2/effort']
        assert 'none' not in before

        service = '/controller_manager/switch_controller'
        # refused, and nothing switched: a name that is no controller (STRICT), a second
        # controller on the claimed interfaces (whatever the strictness)
        unknown = call_service(watcher, sim, SwitchController, service, switch_request(
            ['nope'], ['smc'], SwitchController.Request.STRICT))
        assert not unknown.ok and 'no controller with this name exists' in unknown.message
        conflict = call_service(watcher, sim, SwitchController, service,
                                switch_request(['rbf_smc']))
        assert not conflict.ok and 'currently claimed by another controller' in conflict.message
        again = call_service(watcher, sim, SwitchController, service, switch_request(['smc']))
        assert again.ok and 'no controllers need to be activated' in again.message

        swap = call_service(watcher, sim, SwitchController, service,
                            switch_request(['rbf_smc'], ['smc']))  # strictness 0: the default
        assert swap.ok, swap.message
        watcher.spin_until(lambda: active and active[-1].data == 'rbf_smc', sim, what='swap')
        after = listed(watcher, sim)
        assert (after['smc'].state, after['rbf_smc'].state) == ('inactive', 'active')
        # the plant's parameter follows the service's switch
        from rcl_interfaces.srv import GetParameters
        parameter = call_service(watcher, sim, GetParameters, '/arm_sim/get_parameters',
                                 GetParameters.Request(names=['controller']))
        assert parameter.values[0].string_value == 'rbf_smc'

        off = call_service(watcher, sim, SwitchController, service, switch_request(
            [], ['rbf_smc'], SwitchController.Request.BEST_EFFORT))
        assert off.ok
        watcher.spin_until(lambda: active and active[-1].data == 'none', sim, what='none')
        state = call_service(watcher, sim, GetState, '/rbf_smc/get_state', GetState.Request())
        assert state.current_state.label == 'inactive'
        swapped = len(states)
        watcher.spin_until(lambda: len(states) > swapped + 100, sim, what='steps after')
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    log = procs.output(sim)
    steps = requested_and_applied(log)
    assert len(steps) == 2 and all(applied == requested + 1 for requested, applied in steps)
    run = read_run(str(bag))
    dt = run.time[1] - run.time[0]
    assert [name for _, name in run.switches] == ['smc', 'rbf_smc', 'none']
    assert [round(t / dt) for t, _ in run.switches[1:]] == [applied for _, applied in steps]
    # applied in one step: smc's commands end where rbf_smc's begin
    t_swap, t_off = run.switches[1][0], run.switches[2][0]
    assert run.commands['smc'].time.max() < t_swap == run.commands['rbf_smc'].time.min()
    assert (run.effort[run.time >= t_off] == 0.0).all()


def change_state(watcher, proc, name, label):
    answer = call_service(watcher, proc, ChangeState, f'/{name}/change_state',
                          ChangeState.Request(transition=Transition(label=label)))
    assert answer.success, label


def test_a_controller_taken_out_of_active_from_outside_no_longer_drives_the_plant(
        procs, tmp_path):
    bag = tmp_path / 'bag'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0', '-p', 'peer_timeout:=30.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    with Watcher(procs.domain) as watcher:
        states = watcher.watch(JointState, '/joint_states')
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        diagnostics = watcher.watch(DiagnosticArray, '/diagnostics')
        watcher.spin_until(lambda: len(states) > 100, sim, what='the run')
        change_state(watcher, sim, 'smc', 'deactivate')  # as `ros2 lifecycle set` does
        watcher.spin_until(lambda: active and active[-1].data == 'none', sim, what='smc out')
        count = len(states)
        # lockstep goes on: it does not wait for smc until peer_timeout
        watcher.spin_until(lambda: len(states) > count + 200, sim, what='steps after')
        watcher.spin_until(lambda: any('from outside' in s.message for d in diagnostics
                                       for s in d.status), sim, what='the diagnostics')
        # a controller finalized in the loop: swapped in, then shut down from outside
        swap = call_service(watcher, sim, SwitchController,
                            '/controller_manager/switch_controller', switch_request(['rbf_smc']))
        assert swap.ok, swap.message
        watcher.spin_until(lambda: active and active[-1].data == 'rbf_smc', sim, what='rbf_smc in')
        count = len(states)
        watcher.spin_until(lambda: len(states) > count + 100, sim, what='rbf_smc steps')
        change_state(watcher, sim, 'rbf_smc', 'shutdown')
        watcher.spin_until(lambda: active and active[-1].data == 'none', sim, what='rbf_smc out')
        count = len(states)
        watcher.spin_until(lambda: len(states) > count + 200, sim, what='steps after')
        assert listed(watcher, sim)['rbf_smc'].state == 'finalized'
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    log = procs.output(sim)
    assert "smc went 'inactive' from outside" in log
    assert "rbf_smc went 'finalized' from outside" in log
    run = read_run(str(bag))
    assert [name for _, name in run.switches] == ['smc', 'none', 'rbf_smc', 'none']
    (_, _), (t_out, _), (t_in, _), (t_final, _) = run.switches
    out = (run.time >= t_out) & (run.time < t_in)
    assert (run.effort[out] == 0.0).all() and (run.effort[run.time >= t_final] == 0.0).all()
    # the finalized node answers nothing more, and nothing of it after is recorded
    assert run.commands['rbf_smc'].time.max() < t_final
    assert np.isfinite(run.position).all()


def test_a_switch_the_loop_cannot_reach_in_time_times_out_and_is_dropped(procs, tmp_path):
    bag = tmp_path / 'bag'
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0', '-p', 'peer_timeout:=60.0',
                      '-p', 'real_time_factor:=0.0', '-p', f'bag:={bag}')
    pd = procs.start('pd_controller')
    with Watcher(procs.domain) as watcher:
        active = watcher.watch(String, '/arm_sim/active_controller', LATCHED_QOS)
        states = watcher.watch(JointState, '/joint_states')
        watcher.spin_until(lambda: len(states) > 100 and watcher.node.count_publishers(
            '/pd/commands') > 0, sim, what='the run and pd')
        switch_when_discovered(watcher, 'pd')
        watcher.spin_until(lambda: active and active[-1].data == 'pd', sim, what='pd in')
        pd.send_signal(signal.SIGSTOP)  # lockstep waits for pd's answer: no next step
        try:
            answer = call_service(watcher, sim, SwitchController,
                                  '/controller_manager/switch_controller',
                                  switch_request(['smc'], ['pd'], timeout=1.0))
        finally:
            pd.send_signal(signal.SIGCONT)
        assert not answer.ok and answer.message == 'Switch controller timed out after 1 seconds!'
        count = len(states)
        watcher.spin_until(lambda: len(states) > count + 300, sim, what='steps after')
        assert active[-1].data == 'pd'  # the switch that timed out was dropped
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim) == 0
    assert [name for _, name in read_run(str(bag)).switches] == ['smc', 'pd']
