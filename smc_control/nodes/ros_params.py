"""Declare :class:`~smc_control.parameters.Param` lists as validated ROS 2 parameters."""

from typing import Callable, Dict, Iterable, Optional

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node

from ..parameters import Param

_BIG = 1.0e300


def descriptor(param: Param, name: str) -> ParameterDescriptor:
    """Return the descriptor of ``param``: description, range, read-only flag."""
    text = param.description
    if param.choices:
        text += f' (one of: {", ".join(param.choices)})'
    if param.pattern:
        text += f' (matching {param.pattern})'
    result = ParameterDescriptor(name=name, description=text, read_only=param.read_only,
                                 dynamic_typing=True)
    if param.low is not None or param.high is not None:
        low = -_BIG if param.low is None else param.low
        high = _BIG if param.high is None else param.high
        if param.kind == 'int':
            result.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                 step=1)]
        elif param.kind == 'float':
            result.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                              to_value=float(high), step=0.0)]
        result.additional_constraints = f'every value in [{low:g}, {high:g}]'
    return result


def ros_value(value):
    """Convert a core value (tuples) to what rclpy accepts (lists)."""
    return list(value) if isinstance(value, tuple) else value


class DeclaredParams:
    """A node's declared parameters, validated on every change by their Param."""

    def __init__(self, node: Node):
        """Register the validating callback on ``node``."""
        self.node = node
        self.table: Dict[str, Param] = {}
        self.handlers: Dict[str, Callable[[str, object], None]] = {}
        node.add_on_set_parameters_callback(self._on_set)

    def declare(self, params: Iterable[Param], prefix: str = '',
                defaults: Optional[dict] = None,
                on_change: Optional[Callable[[str, object], None]] = None) -> dict:
        """Declare ``params`` (names prefixed); return their validated values."""
        values = {}
        for param in params:
            name = prefix + param.name
            self.table[name] = param
            default = (defaults or {}).get(param.name, param.default)
            declared = self.node.declare_parameter(name, ros_value(default),
                                                   descriptor(param, name))
            values[param.name] = param.validate(_python(declared.value))
            if on_change:
                self.handlers[name] = on_change
        return values

    def _on_set(self, parameters) -> SetParametersResult:
        validated = []
        for parameter in parameters:
            param = self.table.get(parameter.name)
            if param is None:
                continue
            try:
                validated.append((parameter.name, param.validate(_python(parameter.value))))
            except ValueError as error:
                return SetParametersResult(successful=False, reason=str(error))
        for name, value in validated:
            handler = self.handlers.get(name)
            if handler:
                try:
                    handler(name, value)
                except ValueError as error:
                    return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)


def _python(value):
    """Turn rclpy array values (array.array, numpy) into plain lists."""
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    return list(value)
