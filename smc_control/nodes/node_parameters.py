"""
Another node's parameters, read over its parameter services, and its changes as events.

A ROS run's bag says what ran: the plant asks each node of its loop (controllers, the
reference node) for every parameter it has before the first step, as ``ros2 param dump``
does (``list_parameters``, then ``get_parameters``), and writes them into ``/run_config``
as sections of a params file.  What changes afterwards arrives on ``/parameter_events``
(rcl_interfaces/ParameterEvent, published by every node) and is recorded at the step it
arrives in; the package's controllers also announce each change on
``/<controller>/applied_parameters``, stamped with the first state computed with it,
where the plant records it instead.
"""

import time
from typing import Optional

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python

from .managed import call
from ..bag import contract

#: the parameter every node has that says nothing about the run
NOT_OF_THE_RUN = ('use_sim_time', 'start_type_description_service')
#: the topic every node publishes its parameter changes on (absolute, in every namespace)
PARAMETER_EVENTS = contract.PARAMETER_EVENTS


def fetch(node, executor, target: str, timeout: float) -> Optional[dict]:
    """
    Return ``target``'s parameters {name: value}, or None when it does not answer.

    ``target`` is a node name relative to ``node``'s namespace; the clients are
    destroyed again (a run asks once).
    """
    listing = node.create_client(ListParameters, f'{target}/list_parameters')
    getting = node.create_client(GetParameters, f'{target}/get_parameters')
    deadline = time.monotonic() + timeout
    try:
        while not (listing.service_is_ready() and getting.service_is_ready()):
            if time.monotonic() > deadline:
                return None
            executor.spin_once(timeout_sec=0.01)
        listed = call(executor, listing, ListParameters.Request(), deadline - time.monotonic())
        if listed is None:
            return None
        names = [name for name in listed.result.names if name not in NOT_OF_THE_RUN]
        answer = call(executor, getting, GetParameters.Request(names=names),
                      deadline - time.monotonic())
        if answer is None or len(answer.values) != len(names):
            return None
        return {name: _plain(parameter_value_to_python(value))
                for name, value in zip(names, answer.values)}
    finally:
        node.destroy_client(listing)
        node.destroy_client(getting)


def _plain(value):
    """Return a parameter value as YAML writes it (lists, not arrays)."""
    return value if isinstance(value, (str, bool, int, float)) or value is None else list(value)


def nest(values: dict) -> dict:
    """Turn dotted names ({'reference.amplitude': 1.0}) into a params file's nesting."""
    nested = {}
    for name, value in sorted(values.items()):
        *heads, last = name.split('.')
        level = nested
        for head in heads:
            level = level.setdefault(head, {})
            if not isinstance(level, dict):  # 'a' and 'a.b' both set: keep the flat name
                break
        else:
            level[last] = value
            continue
        nested[name] = value
    return nested
