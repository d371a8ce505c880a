"""
Opening an input file: only a regular file, never a FIFO or a device that would hang a read.

A path that names a FIFO blocks ``open()`` until a writer comes; ``/dev/zero``
never ends.  :func:`open_regular` opens without blocking, checks what it
opened, and refuses anything but a regular file in one line.
"""

import os
import stat
from typing import BinaryIO


class NotARegularFile(ValueError):
    """The path names a FIFO, a device, a socket or a directory."""


def kind_of(mode: int) -> str:
    """Return what a file of ``mode`` is, in words."""
    for test, name in ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO (named pipe)'),
                       (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
                       (stat.S_ISSOCK, 'a socket'), (stat.S_ISREG, 'a regular file')):
        if test(mode):
            return name
    return 'not a regular file'


def check_regular(path: str) -> os.stat_result:
    """Return the status of ``path``; raise NotARegularFile unless it is a regular file."""
    status = os.stat(path)
    if not stat.S_ISREG(status.st_mode):
        raise NotARegularFile(f'{path} is {kind_of(status.st_mode)}, not a regular file')
    return status


def open_regular(path: str) -> BinaryIO:
    """
    Open ``path`` for binary reading if it is a regular file; raise NotARegularFile if not.

    The check is made on what was opened (no window between a check and the
    open), and the open does not block on a FIFO.  OSError as ``open`` raises it.
    """
    descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_CLOEXEC', 0))
    try:
        mode = os.fstat(descriptor).st_mode
        if not stat.S_ISREG(mode):
            raise NotARegularFile(f'{path} is {kind_of(mode)}, not a regular file')
        os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, 'rb')
    except BaseException:
        os.close(descriptor)
        raise
