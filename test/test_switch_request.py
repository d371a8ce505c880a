"""
The controller manager's switch checks (nodes.switch_request), case by case, without ROS.

Each case is one branch of ros2_control's ``ControllerManager::switch_controller_cb`` and
``check_for_interfaces_availability_to_activate`` (controller_manager.cpp, jazzy), for a
plant whose controllers all claim the same effort interfaces.
"""

from controller_manager_msgs.srv import SwitchController
import pytest
from smc_control.nodes import switch_request
from smc_control.nodes.switch_request import BEST_EFFORT, NOTHING_TO_DO, plan, STRICT

EFFORT = ['link1/effort', 'link2/effort']
STATES = {'smc': 'active', 'rbf_smc': 'inactive', 'backstepping': 'inactive',
          'computed_torque': 'unconfigured', 'old': 'finalized'}


def test_the_constants_are_the_service_s():
    request = SwitchController.Request
    assert (switch_request.BEST_EFFORT, switch_request.STRICT, switch_request.AUTO,
            switch_request.FORCE_AUTO) == (request.BEST_EFFORT, request.STRICT, request.AUTO,
                                           request.FORCE_AUTO)


@pytest.mark.parametrize('strictness', [STRICT, BEST_EFFORT, 0, 3, 4])
def test_a_swap_deactivates_and_activates_in_one_request(strictness):
    result = plan(['rbf_smc'], ['smc'], strictness, STATES, EFFORT)
    assert (result.ok, result.target) == (True, 'rbf_smc')
    assert result.strictness == (STRICT if strictness == STRICT else BEST_EFFORT)


def test_deactivating_the_active_one_leaves_none():
    assert plan([], ['smc'], STRICT, STATES, EFFORT).target == 'none'


def test_activating_beside_the_active_one_is_a_conflict_whatever_the_strictness():
    for strictness in (STRICT, BEST_EFFORT):
        result = plan(['rbf_smc'], [], strictness, STATES, EFFORT)
        assert not result.ok and result.target is None
        assert result.message == ("Unable to activate controller 'rbf_smc' since the command "
                                  "interface 'link1/effort' is currently claimed by another "
                                  'controller.')


def test_two_activated_at_once_conflict():
    result = plan(['rbf_smc', 'backstepping'], ['smc'], BEST_EFFORT, STATES, EFFORT)
    assert not result.ok and 'will be used by another controller' in result.message


def test_an_unknown_name_aborts_strict_and_is_dropped_best_effort():
    strict = plan(['nope', 'rbf_smc'], ['smc'], STRICT, STATES, EFFORT)
    assert not strict.ok and strict.message == (
        "Could not activate controller with name 'nope' because no controller with this "
        'name exists')
    best = plan(['nope', 'rbf_smc'], ['smc'], BEST_EFFORT, STATES, EFFORT)
    assert (best.ok, best.target) == (True, 'rbf_smc')
    # best effort fails only when none of a list's names exists
    assert not plan(['nope', 'nada'], [], BEST_EFFORT, STATES, EFFORT).ok
    assert not plan([], ['nope'], BEST_EFFORT, STATES, EFFORT).ok


def test_states_that_cannot_be_activated():
    for name, words in (('computed_torque', "is in 'unconfigured' state"),
                        ('old', "is not in 'inactive' state"), ('smc', 'is already active')):
        strict = plan([name], [], STRICT, STATES, EFFORT)
        assert not strict.ok and words in strict.message, name
        best = plan([name], [], BEST_EFFORT, STATES, EFFORT)
        assert (best.ok, best.message, best.target) == (True, NOTHING_TO_DO, None), name


def test_deactivating_an_inactive_one():
    strict = plan([], ['rbf_smc'], STRICT, STATES, EFFORT)
    assert not strict.ok and 'can not be deactivated since it is not active' in strict.message
    assert plan([], ['rbf_smc'], BEST_EFFORT, STATES, EFFORT).message == NOTHING_TO_DO


def test_a_restart_keeps_the_controller():
    result = plan(['smc'], ['smc'], STRICT, STATES, EFFORT)
    assert (result.ok, result.target) == (True, 'smc')


def test_an_empty_request_has_nothing_to_do():
    result = plan([], [], STRICT, STATES, EFFORT)
    assert (result.ok, result.message, result.target) == (True, NOTHING_TO_DO, None)


def test_from_none_a_controller_is_activated():
    states = dict(STATES, smc='inactive')
    assert plan(['backstepping'], [], STRICT, states, EFFORT).target == 'backstepping'
