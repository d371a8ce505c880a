"""
YAML from outside (params files, ``--set`` values, a bag's /run_config), loaded with bounds.

Always PyYAML's safe loader: no Python objects are ever constructed.  On top
of it the text is bounded in size, must be UTF-8, and the loaded document is
bounded in the number of values it expands to, so that an alias bomb (a few
lines whose aliases nest into billions of values) is refused instead of
exhausting memory in whatever walks the document.  Errors are one line.
"""

import re
from typing import Any, Union

import yaml

#: largest YAML text accepted [bytes]
MAX_BYTES = 1 << 20
#: most values (scalars and containers, aliases counted each time) a document may expand to
MAX_VALUES = 100_000
#: characters of a value that an error message repeats
SHOWN = 200


class _Loader(yaml.SafeLoader):
    """
    PyYAML's safe loader, reading as floats the literals YAML 1.2 and rcl read as floats.

    YAML 1.1 wants a dot and a signed exponent, so PyYAML reads ``1e5`` and
    ``1.0e5`` as strings; a user typing ``--set rate=1e5`` means a number.
    """


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$'),
    list('-+0123456789.'))


class YamlError(ValueError):
    """The text is not acceptable YAML; the message is one line."""


def shown(value: Any) -> str:
    """Return ``repr(value)``, cut to :data:`SHOWN` characters, for an error message."""
    text = repr(value)
    if len(text) > SHOWN:
        text = text[:SHOWN] + f'... ({len(text)} characters)'
    return text


def _count_values(value, budget: int) -> int:
    """Return ``budget`` less the values in ``value``; stop early below zero."""
    stack = [value]
    while stack and budget >= 0:
        item = stack.pop()
        budget -= 1
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, (list, tuple)):
            stack.extend(item)
    return budget


def load(text: Union[str, bytes], source: str) -> Any:
    """Return the YAML document in ``text``; raise YamlError naming ``source`` otherwise."""
    if isinstance(text, bytes):
        if len(text) > MAX_BYTES:
            raise YamlError(f'{source} is {len(text)} bytes; at most {MAX_BYTES} are read')
        try:
            text = text.decode('utf-8')
        except UnicodeDecodeError as error:
            raise YamlError(f'{source} is not UTF-8 text (byte 0x{text[error.start]:02x} at '
                            f'offset {error.start})') from None
    elif len(text) > MAX_BYTES:
        raise YamlError(f'{source} is {len(text)} characters; at most {MAX_BYTES} are read')
    try:
        document = yaml.load(text, Loader=_Loader)  # SafeLoader with the floats above
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or type(error).__name__
        raise YamlError(f'{source} is not valid YAML: {problem}{where}') from None
    except RecursionError:
        raise YamlError(f'{source} nests too deeply') from None
    if _count_values(document, MAX_VALUES) < 0:
        raise YamlError(f'{source} expands to more than {MAX_VALUES} values (aliases '
                        'included); refused')
    return document
