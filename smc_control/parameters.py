"""
Typed, validated parameter declarations shared by the CLI, config files and ROS nodes.

Every tunable number in the package is declared once as a :class:`Param`; the
offline simulator validates ``--params``/``--set`` values with it and the ROS
nodes turn it into a ``ParameterDescriptor`` with the same range and reason.
"""

from dataclasses import dataclass
import math
import re
from typing import Any, Optional, Sequence, Tuple

from .safe_yaml import shown


@dataclass(frozen=True)
class Param:
    """One declared parameter: name, default, meaning, admissible values."""

    name: str
    default: Any
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    choices: Optional[Tuple[str, ...]] = None
    read_only: bool = False
    length: Optional[int] = None
    #: a string parameter must match this regular expression whole
    pattern: Optional[str] = None
    #: the range ``smc_control tune`` searches for this gain (per value of a list)
    tune: Optional[Tuple[float, float]] = None

    @property
    def kind(self) -> str:
        """Return 'bool', 'int', 'float', 'str' or 'float_list' from the default."""
        if isinstance(self.default, bool):
            return 'bool'
        if isinstance(self.default, int):
            return 'int'
        if isinstance(self.default, float):
            return 'float'
        if isinstance(self.default, str):
            return 'str'
        return 'float_list'

    def admissible(self) -> str:
        """Describe the admissible values in a few words: range, choices, pattern, length."""
        parts = []
        if self.choices:
            parts.append(' | '.join(self.choices))
        if self.pattern:
            parts.append(f'matching {self.pattern}')
        if self.low is not None or self.high is not None:
            low = '-inf' if self.low is None else f'{self.low:g}'
            high = 'inf' if self.high is None else f'{self.high:g}'
            parts.append(f'[{low}, {high}]' + (' each' if self.kind == 'float_list' else ''))
        if self.kind == 'float_list':
            parts.append(f'{self.length or len(self.default)} values')
        if self.read_only:
            parts.append('read-only on ROS')
        return ', '.join(parts) or '-'

    def validate(self, value: Any) -> Any:
        """Return ``value`` coerced to this parameter's type, or raise ValueError with a reason."""
        kind = self.kind
        if kind == 'bool':
            if isinstance(value, str) and value.lower() in ('true', 'false'):
                return value.lower() == 'true'
            if not isinstance(value, bool):
                raise ValueError(f'{self.name} must be true or false, got {shown(value)}')
            return value
        if kind == 'str':
            if not isinstance(value, str):
                raise ValueError(f'{self.name} must be a string, got {shown(value)}')
            if self.choices and value not in self.choices:
                raise ValueError(
                    f'{self.name} must be one of {", ".join(self.choices)}; got {shown(value)}')
            if self.pattern and not re.fullmatch(self.pattern, value):
                raise ValueError(f'{self.name} must match {self.pattern}; got {shown(value)}')
            return value
        if kind == 'int':
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or float(value) != int(value):
                raise ValueError(f'{self.name} must be an integer, got {shown(value)}')
            self._check_range(int(value))
            return int(value)
        if kind == 'float':
            number = _as_float(self.name, value)
            self._check_range(number)
            return number
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * (self.length or len(self.default))
        if not isinstance(value, (list, tuple)):
            raise ValueError(f'{self.name} must be a list of numbers, got {shown(value)}')
        numbers = tuple(_as_float(self.name, v) for v in value)
        expected = self.length or len(self.default)
        if len(numbers) != expected:
            raise ValueError(f'{self.name} needs {expected} values, got {len(numbers)}')
        for number in numbers:
            self._check_range(number)
        return numbers

    def _check_range(self, number: float) -> None:
        if self.low is not None and number < self.low:
            raise ValueError(f'{self.name} must be >= {self.low:g}, got {number:g}')
        if self.high is not None and number > self.high:
            raise ValueError(f'{self.name} must be <= {self.high:g}, got {number:g}')


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a number, got {shown(value)}')
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f'{name} must be finite, got {shown(value)}')
    return number


def gain(name: str, default: Any, description: str, **kwargs) -> Param:
    """Declare a gain: a parameter that is non-negative unless told otherwise."""
    kwargs.setdefault('low', 0.0)
    return Param(name, default, description, **kwargs)


def defaults(params: Sequence[Param]) -> dict:
    """Return ``{name: default}`` for a sequence of declarations."""
    return {p.name: p.default for p in params}


def resolve(params: Sequence[Param], values: dict, where: str) -> dict:
    """Merge ``values`` over the defaults, validating each; unknown names raise ValueError."""
    table = {p.name: p for p in params}
    unknown = sorted(set(values) - set(table))
    if unknown:
        raise ValueError(
            f'unknown {where} parameter {shown(unknown[0])}; valid: {", ".join(sorted(table))}')
    merged = defaults(params)
    for name, value in values.items():
        merged[name] = table[name].validate(value)
    return merged
