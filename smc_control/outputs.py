"""
Output files and directories that are never overwritten by accident nor left half-written.

Every command that writes a result checks its destinations before it starts
work (:func:`check_new`), then writes into a temporary sibling and renames it
into place once complete (:class:`Pending`): an interrupted or failed write
leaves the destination as it was.  An existing destination is replaced only
when the user asked for it (``--force``).
"""

import contextlib
import json
import math
import os
import shutil
import tempfile
from typing import Iterator, Optional


class OutputError(Exception):
    """A destination cannot be written; the message says which and why."""


class WriteFailed(Exception):
    """Writing an output failed part-way (a full disk, say); nothing was left behind."""


def check_new(path: str, kind: str, force: Optional[bool] = False) -> str:
    """
    Refuse ``path`` as a destination of ``kind`` ('file' or 'directory'), or return it.

    Missing parent directories are created when it is written, as ``ros2 bag
    record -o`` does, so the nearest existing one must be a writable directory;
    the path itself must not exist, unless ``force`` and it is already of that
    kind (``force`` None: the caller offers no ``--force``).
    """
    if not path:
        raise OutputError('empty output path')
    parent = os.path.dirname(os.path.abspath(path))
    existing = parent
    while not os.path.lexists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise OutputError(f'cannot write {path}: {existing} is not a directory')
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f'cannot write {path}: directory {existing} is not writable')
    if os.path.lexists(path):
        is_dir = os.path.isdir(path) and not os.path.islink(path)
        if (kind == 'directory') != is_dir:
            raise OutputError(f'cannot write the {kind} {path}: a '
                              f'{"directory" if is_dir else "file"} of that name exists')
        if not force:
            hint = '' if force is None else '; pass --force to replace it'
            raise OutputError(f'{path} exists already{hint} (nothing was overwritten)')
    return path


class Pending:
    """
    A new file or directory written under a temporary sibling name, renamed on commit.

    ``path`` is where to write now; :meth:`commit` moves it to ``target``
    (replacing an existing one only if ``force``), :meth:`abort` removes it;
    ``done`` says either happened, ``committed`` that the output is in place.
    With ``suffix`` the temporary name is ``target + suffix`` (a recording
    that may need recovery); otherwise it is a unique hidden name.
    """

    def __init__(self, target: str, kind: str, force: Optional[bool] = False, suffix: str = '',
                 create: bool = True):
        """
        Check ``target`` and create the temporary sibling (empty).

        With ``create`` false (and a ``suffix``) the caller creates it.
        """
        check_new(target, kind, force)
        self.target, self.kind, self.force = target, kind, force
        parent, name = os.path.split(os.path.abspath(target))
        self.done = self.committed = False
        try:
            os.makedirs(parent, exist_ok=True)
            if suffix:
                self.path = target + suffix
                if os.path.lexists(self.path):
                    raise FileExistsError(self.path)
                if not create:
                    return
                if kind == 'directory':
                    os.mkdir(self.path)
                else:
                    os.close(os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
            elif kind == 'directory':
                self.path = tempfile.mkdtemp(prefix=f'.{name}.', suffix='.tmp', dir=parent)
            else:
                handle, self.path = tempfile.mkstemp(prefix=f'.{name}.', suffix='.tmp',
                                                     dir=parent)
                os.close(handle)
        except FileExistsError:
            raise OutputError(f'{target + suffix} exists already (a run that did not finish?); '
                              'recover or remove it first') from None
        except OSError as error:
            raise OutputError(f'cannot write {target}: {error.strerror}') from None
        if kind == 'directory':
            os.chmod(self.path, 0o755)  # mkdtemp's 0700 would hide results from other users
        else:
            os.chmod(self.path, 0o644)

    def commit(self) -> str:
        """Move the written output to its target; return the target."""
        if os.path.lexists(self.target):
            if not self.force:  # appeared while we worked
                raise OutputError(f'{self.target} appeared while writing; the result stays '
                                  f'in {self.path}')
            if self.kind == 'directory':
                old = tempfile.mkdtemp(prefix='.old.', dir=os.path.dirname(
                    os.path.abspath(self.target)))
                os.rename(self.target, os.path.join(old, 'x'))
                os.rename(self.path, self.target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(self.path, self.target)
        else:
            os.rename(self.path, self.target)
        self.done = self.committed = True
        return self.target

    def abort(self) -> None:
        """Remove the temporary output (idempotent)."""
        if self.done:
            return
        self.done = True
        if os.path.isdir(self.path) and not os.path.islink(self.path):
            shutil.rmtree(self.path, ignore_errors=True)
        elif os.path.lexists(self.path):
            os.unlink(self.path)


@contextlib.contextmanager
def writing(target: str, kind: str, force: bool = False) -> Iterator[str]:
    """
    Yield a temporary path to write ``target`` into; commit on success, remove on error.

    An OSError while writing (a full disk, say) becomes a WriteFailed.
    """
    pending = Pending(target, kind, force)
    try:
        yield pending.path
        pending.commit()
    except OSError as error:
        pending.abort()
        raise WriteFailed(f'writing {target} failed: {error.strerror or error}; nothing was '
                          'left behind') from None
    except BaseException:
        pending.abort()
        raise


def write_text(target: str, text: str, force: bool = False) -> str:
    """Write ``text`` to a new file ``target`` (see :func:`writing`); return the target."""
    with writing(target, 'file', force) as path:
        with open(path, 'w', encoding='utf-8') as handle:
            handle.write(text)
    return target


def json_safe(value):
    """Make ``value`` JSON-safe: NaN and inf become None, numpy scalars Python numbers."""
    if hasattr(value, 'tolist'):  # a numpy array or scalar
        value = value.tolist()
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(target: str, value, force: bool = False) -> str:
    """Write ``value`` (made JSON-safe) as indented JSON to a new file ``target``."""
    return write_text(target, json.dumps(json_safe(value), indent=2), force)


def cache_folder(kind: str, version: str, base: Optional[str] = None) -> str:
    """
    Return a writable folder for version ``version`` of compiled code of ``kind``.

    Under ``base`` if given, else the user's cache (``XDG_CACHE_HOME`` or
    ~/.cache)/smc_control/``kind``; the temporary directory where that cannot be
    written; '' where neither can.
    """
    home = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    bases = [base or os.path.join(home, 'smc_control', kind),
             os.path.join(tempfile.gettempdir(), f'smc_control-{kind}-{os.getuid()}')]
    for folder in (os.path.join(b, version) for b in bases):
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError:
            continue
        if os.access(folder, os.W_OK):
            return folder
    return ''
