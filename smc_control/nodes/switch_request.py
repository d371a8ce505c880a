"""
The controller manager's ``switch_controller`` checks, for a plant with one effort claim.

ros2_control's ``ControllerManager::switch_controller_cb`` (controller_manager.cpp,
jazzy) checks a request before the control loop applies it: every name must be a
loaded controller, a controller to activate must be inactive (not already active,
unless it is deactivated in the same request), one to deactivate must be active, and
the controllers active afterwards must not claim the same command interface.  What
fails is dropped under BEST_EFFORT and aborts the whole request under STRICT; a
request left with nothing to do succeeds with the manager's own message.  A strictness
of 0 takes the manager's default (``defaults.switch_controller.strictness``,
best_effort); AUTO and FORCE_AUTO resolve controller chains, and with no chained
controllers they reduce, as in that code, to BEST_EFFORT.

Here every controller claims the effort interface of every actuated joint, so at most
one is active: :func:`plan` returns the one that is active after the request (or
``none``).  It is plain Python, tested without ROS; the plant node applies the plan at
a control step (``plant_node``).
"""

from dataclasses import dataclass
from typing import Dict, Optional, Sequence

#: SwitchController.Request's constants (controller_manager_msgs, jazzy)
BEST_EFFORT, STRICT, AUTO, FORCE_AUTO = 1, 2, 3, 4
#: the controller manager's ``defaults.switch_controller.strictness`` default
DEFAULT_STRICTNESS = BEST_EFFORT
NOTHING_TO_DO = ('After checking the controllers, no controllers need to be activated or '
                 'deactivated.')
#: the manager's answer timeout when a request gives none (``timeout`` of 0)
DEFAULT_TIMEOUT = 1.0


@dataclass
class SwitchPlan:
    """What a request comes to: whether it is accepted, why not, and the outcome."""

    ok: bool
    message: str
    #: the controller active after the switch ('none': none), or None when nothing changes
    target: Optional[str] = None
    strictness: int = DEFAULT_STRICTNESS


def effective_strictness(strictness: int) -> int:
    """Return the strictness applied (0: the manager's default; AUTO, FORCE_AUTO: BEST_EFFORT)."""
    if strictness == STRICT:
        return STRICT
    return DEFAULT_STRICTNESS if strictness == 0 else BEST_EFFORT


def plan(activate: Sequence[str], deactivate: Sequence[str], strictness: int,
         states: Dict[str, str], interfaces: Sequence[str]) -> SwitchPlan:
    """
    Check a switch request against the loaded controllers' lifecycle ``states``.

    ``states``: every loaded controller's lifecycle state label ('unconfigured',
    'inactive', 'active', 'finalized'); ``interfaces``: the command interfaces every
    controller claims (``joint/effort``), named in a conflict's message.
    """
    strictness = effective_strictness(strictness)
    strict = strictness == STRICT
    lists = {}
    for action, names in (('deactivate', deactivate), ('activate', activate)):
        found, ok = [], True
        for name in names:
            if name in states:
                found.append(name)
                ok = True
                continue
            message = (f"Could not {action} controller with name '{name}' because no "
                       'controller with this name exists')
            if strict:
                return SwitchPlan(False, message, strictness=strictness)
            ok = bool(found)  # as the manager: an error only while nothing was found
        if not ok:
            return SwitchPlan(False, message, strictness=strictness)
        lists[action] = found
    to_deactivate, to_activate = [], []
    for name in lists['activate']:
        state = states[name]
        if state == 'unconfigured':
            problem = (f"Controller with name '{name}' is in 'unconfigured' state. The "
                       "controller needs to be configured to be in 'inactive' state before "
                       'it can be checked and activated.')
        elif state == 'active' and name not in lists['deactivate']:
            problem = f"Controller with name '{name}' is already active."
        elif state not in ('inactive', 'active'):
            problem = (f"Controller with name '{name}' is not in 'inactive' state. The "
                       "controller needs to be in 'inactive' state before it can be checked "
                       'and activated.')
        else:
            problem = None
        if problem and strict:
            return SwitchPlan(False, problem, strictness=strictness)
        if not problem and name not in to_activate:
            to_activate.append(name)
    for name in lists['deactivate']:
        if states[name] != 'active':
            if strict:
                return SwitchPlan(False, f"Controller with name '{name}' can not be "
                                  'deactivated since it is not active.', strictness=strictness)
            continue
        if name not in to_deactivate:
            to_deactivate.append(name)
    if not to_activate and not to_deactivate:
        return SwitchPlan(True, NOTHING_TO_DO, strictness=strictness)
    # check_for_interfaces_availability_to_activate: an error whatever the strictness
    interface = interfaces[0] if interfaces else 'effort'
    claimed = any(state == 'active' and name not in to_deactivate
                  for name, state in states.items())
    coming = False
    for name in to_activate:
        if name in to_deactivate:  # restarted in the same request
            continue
        if claimed:
            return SwitchPlan(False, f"Unable to activate controller '{name}' since the command "
                              f"interface '{interface}' is currently claimed by another "
                              'controller.', strictness=strictness)
        if coming:
            return SwitchPlan(False, f"Unable to activate controller '{name}' since the command "
                              f"interface '{interface}' will be used by another controller "
                              'that is being activated.', strictness=strictness)
        coming = True
    after = [name for name, state in states.items()
             if state == 'active' and name not in to_deactivate] + to_activate
    return SwitchPlan(True, '', after[0] if after else 'none', strictness)
