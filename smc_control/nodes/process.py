"""
What every executable of the package does as a process: start rclpy, spin, stop cleanly.

``spin_nodes`` runs nodes until SIGINT or SIGTERM; ``probed`` reads a
few parameters (which system, which controller type) before the real node
exists; the timer-slack and scheduling helpers serve the 1 kHz loop.  Exit
codes: 0 done, 1 the run failed, 2 bad parameters.
"""

import contextlib
import ctypes
import os
import signal
import sys

import rclpy
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .executor import loop_executor
from .ros_params import DeclaredParams, use_command_line
from ..inputs import check_regular, NotARegularFile
from ..outputs import OutputError, WriteFailed

#: prctl(2) option: the calling thread's timer slack in nanoseconds
PR_SET_TIMERSLACK = 29

SETUP_ERRORS = (ValueError, InvalidParameterValueException, ParameterException,
                OutputError, WriteFailed)


def tighten_timer_slack():
    """
    Let timed waits of this process (and of the DDS threads it starts) wake on time.

    Linux lets a timed wait overrun by the thread's timer slack, 50 us by
    default: a realtime step's pacing wait woke that late, and every
    zero-timeout wait of rmw_fastrtps cost about 90 us instead of 20 us.
    """
    if sys.platform.startswith('linux'):
        try:
            ctypes.CDLL(None).prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0)
        except (OSError, AttributeError):
            pass


def apply_thread_priority(priority: int, logger) -> None:
    """
    Put every thread of this process (the DDS ones too) under SCHED_FIFO at ``priority``.

    Without the permission the process runs on with the default scheduler and
    a warning, as ros2_control's controller manager does.
    """
    if priority <= 0:
        return
    try:
        for thread in os.listdir('/proc/self/task'):
            os.sched_setscheduler(int(thread), os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as error:
        logger.warn(f'could not set SCHED_FIFO priority {priority} ({error}); running with '
                    'the default scheduler (grant CAP_SYS_NICE or an rtprio limit in '
                    '/etc/security/limits.conf)')
    else:
        logger.info(f'threads under SCHED_FIFO priority {priority}')


def params_file_problem(argv):
    """Return why a ``--params-file`` of ``argv``'s --ros-args cannot be read, or None."""
    tokens = list(argv or [])
    for flag, path in zip(tokens, tokens[1:]):
        if flag == '--params-file':
            try:
                check_regular(path)
            except OSError as error:
                return f'cannot read params file {path}: {error.strerror}'
            except NotARegularFile as error:  # rcl would block reading a FIFO
                return f'params file {error}'
    return None


def init(argv):
    """
    Start rclpy for ``argv`` (its --ros-args), with this process's own signal handling.

    SIGINT and SIGTERM are caught from here on, before any node can be
    discovered: a background job of a shell starts with SIGINT ignored, and
    a stop sent between discovery and the spin was lost (the process ran on).
    A params file that is not a regular file ends the process with one line
    and exit code 2 before rcl reads it.
    """
    catch_stop_signals()
    problem = params_file_problem(argv)
    if problem:
        sys.exit(fail(argv[0] if argv else 'smc_control', problem))
    tighten_timer_slack()
    use_command_line(argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)


#: what a stop signal calls, and whether one has come
_on_stop = []
_stopped = []


def _stop(*_):
    _stopped.append(True)
    for callback in _on_stop:
        callback()


def catch_stop_signals():
    """From now on, SIGINT and SIGTERM ask this process to stop (``on_stop``)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)


def on_stop(callback):
    """Call ``callback`` on SIGINT or SIGTERM; at once if one has come already."""
    _on_stop.append(callback)
    if _stopped:
        callback()


def fail(name, error) -> int:
    """Print a setup error as one line; return exit code 2."""
    print(f'{name}: {error}', file=sys.stderr)
    return 2


def shutdown(executor, nodes):
    """Destroy ``nodes``, then the executor and rclpy."""
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    if rclpy.ok():
        rclpy.shutdown()


def spin_nodes(argv, build) -> int:
    """Build nodes with ``build(argv)`` and spin them until SIGINT or SIGTERM."""
    init(argv)
    executor = loop_executor()
    try:
        nodes = build(argv)
    except SETUP_ERRORS as error:
        shutdown(executor, [])
        return fail(argv[0] if argv else 'smc_control', error)
    for node in nodes:
        executor.add_node(node)
    for node in nodes:
        apply_thread_priority(getattr(node, 'thread_priority', 0), node.get_logger())
    stopping = []
    on_stop(lambda: stopping.append(True))
    code = 0
    try:
        while not stopping:
            executor.spin_once(timeout_sec=0.1)
    except WriteFailed as error:  # a full disk, say: the partial bag is already removed
        print(f'{argv[0] if argv else "smc_control"}: {error}', file=sys.stderr)
        code = 1
    finally:
        for node in nodes:
            close = getattr(node, 'close', None)
            if close:
                close()
        shutdown(executor, nodes)
    return code


@contextlib.contextmanager
def probed(params):
    """
    Yield a few parameters (system, type), read before the real node exists.

    Build the real node inside the block.  The probe node takes the real
    node's name (its remapping, its params-file sections), so it goes before
    the block runs; a hidden node of no name from the command line, with no
    rosout and no services, holds the process's DDS participant meanwhile.
    The probe node, destroyed as the only node, took the participant with it,
    and Fast DDS can deadlock destroying a participant while discovery
    callbacks run: caught once in a few hundred starts of seven processes at
    once, the process never got to spin, and no signal ended it.
    """
    holder = Node('_smc_control_participant', use_global_arguments=False, enable_rosout=False,
                  start_parameter_services=False)
    try:
        node = Node('_smc_control_probe')
        try:
            values = DeclaredParams(node).declare(params)
        finally:
            node.destroy_node()
        yield values
    finally:
        holder.destroy_node()
