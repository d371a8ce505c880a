"""
Declare :class:`~smc_control.parameters.Param` lists as validated ROS 2 parameters.

Precedence, as users of ``ros2 run`` and ``ros2 launch`` expect it: a later
``--params-file`` wins over an earlier one, and ``-p`` wins over every file.
rcl merges the files by node name instead: a ``/**`` section comes before the
node's own section if any file had a ``/**`` first, whatever file holds it.
launch_ros writes a node's ``<param name= value=/>`` entries into a temporary
file under ``/**`` (or the node's full name, with ``name=`` and ``namespace=``)
and passes it after the ``from=`` file (``launch_ros/actions/node.py``,
``_create_params_file_from_dict``), so the shipped ``config/arm.yaml``, whose
``/**`` section comes first, would win over every launch argument.  So the
process's own files, in order, then its ``-p`` values (:func:`use_command_line`)
are applied over what rcl resolved.  Sections with other wildcards are left to rcl.
"""

from typing import Callable, Dict, Iterable, List, Optional, Tuple

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from .. import safe_yaml
from ..config import flatten
from ..inputs import open_regular
from ..parameters import Param

_BIG = 1.0e300
#: the ``-p`` values of this process's --ros-args: (node name or None, name, value)
_COMMAND_LINE: List[Tuple[Optional[str], str, object]] = []
#: the values of its ``--params-file`` files, in order: (node name or None, name, value)
_FILES: List[Tuple[Optional[str], str, object]] = []


def file_values(path: str) -> List[Tuple[Optional[str], str, object]]:
    """
    Return the (node name or None for ``/**``, name, value) entries of a params file.

    A file that cannot be read gives none: rcl reports it.  In a file, ``/**``
    comes before the node sections, as rcl applies a node's own section over it.
    """
    try:
        with open_regular(path) as stream:
            document = safe_yaml.load(stream.read(safe_yaml.MAX_BYTES + 1), path)
    except (OSError, ValueError):
        return []
    if not isinstance(document, dict):
        return []
    entries = []
    for key in sorted(document, key=lambda k: k != '/**'):
        section = document[key]
        if not isinstance(key, str) or not isinstance(section, dict) \
                or not isinstance(section.get('ros__parameters'), dict):
            continue
        if key != '/**' and '*' in key:
            continue  # other wildcards: rcl's resolution stands
        node = None if key == '/**' else key.lstrip('/')
        entries += [(node, name, value)
                    for name, value in flatten(section['ros__parameters']).items()]
    return entries


def use_command_line(argv) -> None:
    """Remember the ``-p``/``--param`` values and params files of ``argv``'s --ros-args."""
    _COMMAND_LINE.clear()
    _FILES.clear()
    inside, tokens = False, list(argv or [])
    for i, token in enumerate(tokens):
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif inside and token == '--params-file' and i + 1 < len(tokens):
            _FILES.extend(file_values(tokens[i + 1]))
        elif inside and token in ('-p', '--param') and i + 1 < len(tokens):
            target, sep, text = tokens[i + 1].partition(':=')
            if not sep:
                continue
            node, _, name = target.rpartition(':')
            try:
                value = safe_yaml.load(text, f'-p {safe_yaml.shown(name)}')
            except safe_yaml.YamlError:
                value = text  # rcl takes what YAML cannot read as a string
            _COMMAND_LINE.append((node.lstrip('/') or None, name, value))


def given_value(node: Node, name: str) -> Tuple[bool, object]:
    """Return (found, value) of the last file entry, then ``-p``, for ``name`` of ``node``."""
    found, value = False, None
    own = {node.get_name(), node.get_fully_qualified_name().lstrip('/')}
    for target, key, given in _FILES + _COMMAND_LINE:
        if key == name and (target is None or target in own):
            found, value = True, given
    return found, value


def honour_sim_time(node: Node) -> None:
    """
    Apply a command-line ``-p use_sim_time:=...`` over the params files, as every ``-p``.

    The package's nodes run on message stamps, so they work with sim time or
    without: use_sim_time only decides what their logs and ROS time follow.
    It is false unless the user sets it, as for any ROS node (sim time would add
    a /clock callback per node and tick).
    """
    found, value = given_value(node, 'use_sim_time')
    if found:
        node.set_parameters([Parameter('use_sim_time', value=bool(value))])


def declare_plant(declared: 'DeclaredParams', system) -> tuple:
    """Declare the plant parameters; return (the system for that plant, their values)."""
    plant = declared.declare(system.model_params, prefix='plant.')
    return system.specialize(plant), plant


def descriptor(param: Param, name: str, read_only: Optional[bool] = None) -> ParameterDescriptor:
    """Return the descriptor of ``param``: description, range, read-only flag (its own)."""
    read_only = param.read_only if read_only is None else read_only
    text = param.description
    if param.choices:
        text += f' (one of: {", ".join(param.choices)})'
    if param.pattern:
        text += f' (matching {param.pattern})'
    result = ParameterDescriptor(name=name, description=text, read_only=read_only,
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
        self._incoming: Dict[str, object] = {}
        node.add_on_set_parameters_callback(self._on_set)

    def value(self, name: str):
        """
        Return the value of ``name``, as the request being applied sets it if it does.

        A handler reads here the parameters that go with its own: those set in
        the same request (``set_parameters_atomically``), in any order.
        """
        if name in self._incoming:
            return self._incoming[name]
        return _python(self.node.get_parameter(name).value)

    def in_request(self, name: str) -> bool:
        """Whether the request being applied sets ``name`` (as well as the one handled)."""
        return name in self._incoming

    def declare(self, params: Iterable[Param], prefix: str = '',
                defaults: Optional[dict] = None,
                on_change: Optional[Callable[[str, object], None]] = None,
                changeable: Optional[Iterable[str]] = None) -> dict:
        """
        Declare ``params`` (names prefixed); return their validated values.

        A change of one of them goes to ``on_change`` once validated; the others,
        and every one of those not named in ``changeable`` (when given), are
        read-only: nothing reads them after the start.
        """
        changeable = None if changeable is None else set(changeable)
        values = {}
        for param in params:
            name = prefix + param.name
            self.table[name] = param
            default = (defaults or {}).get(param.name, param.default)
            given, value = given_value(self.node, name)
            # a value nothing reads after the start is read-only: a change could only be
            # accepted and ignored
            fixed = on_change is None or (changeable is not None and param.name not in changeable)
            described = descriptor(param, name, read_only=param.read_only or fixed)
            if given:  # over any params file (module docstring)
                declared = self.node.declare_parameter(name, ros_value(param.validate(value)),
                                                       described, ignore_override=True)
            else:
                declared = self.node.declare_parameter(name, ros_value(default), described)
            values[param.name] = param.validate(_python(declared.value))
            if not fixed:
                self.handlers[name] = on_change
        return values

    def _on_set(self, parameters) -> SetParametersResult:
        validated = []
        # any error refuses the request and keeps the node: a value may pass our check and
        # still make the client library raise (a name it cannot turn into a topic)
        for parameter in parameters:
            param = self.table.get(parameter.name)
            if param is None:
                continue
            try:
                validated.append((parameter.name, param.validate(_python(parameter.value))))
            except Exception as error:  # a refusal, never a crash of the node
                return _refused(error)
        self._incoming = dict(validated)
        try:
            for name, value in validated:
                handler = self.handlers.get(name)
                if handler:
                    try:
                        handler(name, value)
                    except Exception as error:  # a refusal, never a crash of the node
                        return _refused(error)
        finally:
            self._incoming = {}
        return SetParametersResult(successful=True)


def _refused(error: Exception) -> SetParametersResult:
    """Return the refusal of a parameter change that raised ``error``, in one line."""
    text = ' '.join(str(error).split())[:300] or type(error).__name__
    if not isinstance(error, ValueError):
        text = f'{type(error).__name__}: {text}'
    return SetParametersResult(successful=False, reason=text)


def _python(value):
    """Turn rclpy array values (array.array, numpy) into plain lists."""
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    return list(value)
