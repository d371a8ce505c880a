"""
Process entry points: a whole loop in one process, or single nodes.

``arm_sim`` (and ``pendulum_sim``, ``cartpole_sim``) starts the plant node
``/<system>_sim``, the reference node and one node per controller of the
system, all as separate nodes on one executor; ``-p plant_only:=true`` starts
the plant alone so that the others can run in other processes.  SIGINT and
SIGTERM stop the run cleanly (the bag is closed).  Exit codes: 0 done,
1 the run failed (the plant diverged), 2 bad parameters.
"""

import ctypes
import os
import signal
import sys

import rclpy
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.signals import SignalHandlerOptions

from .executor import LoopExecutor
from .ros_params import use_command_line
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


def _init(argv):
    tighten_timer_slack()
    use_command_line(argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)


def _on_signals(callback):
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: callback())


def _fail(name, error) -> int:
    print(f'{name}: {error}', file=sys.stderr)
    return 2


def _shutdown(executor, nodes):
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    if rclpy.ok():
        rclpy.shutdown()


def run_system(system_name, argv) -> int:
    """Run a system's loop (plant, reference, controllers); return the exit code."""
    from .controller_node import ControllerNode
    from .plant_node import PlantNode
    from .reference_node import ReferenceNode
    _init(argv)
    executor = LoopExecutor()
    nodes = []
    try:
        plant = PlantNode(system_name)
        nodes.append(plant)
        if not plant.config.run['plant_only']:
            nodes.append(ReferenceNode(system_name))
            for name in plant.system.controllers:
                if name != 'none':
                    nodes.append(ControllerNode(system_name, name))
    except SETUP_ERRORS as error:
        _shutdown(executor, nodes)
        return _fail(f'{system_name}_sim', error)
    for node in nodes:
        executor.add_node(node)
    apply_thread_priority(plant.config.run['thread_priority'], plant.get_logger())

    def stop():
        plant.stop_requested = True
    _on_signals(stop)
    try:
        return plant.run(executor)
    finally:
        _shutdown(executor, nodes)


def spin_nodes(argv, build) -> int:
    """Build nodes with ``build(argv)`` and spin them until SIGINT or SIGTERM."""
    _init(argv)
    executor = LoopExecutor()
    try:
        nodes = build(argv)
    except SETUP_ERRORS as error:
        _shutdown(executor, [])
        return _fail(argv[0] if argv else 'smc_control', error)
    for node in nodes:
        executor.add_node(node)
    for node in nodes:
        apply_thread_priority(getattr(node, 'thread_priority', 0), node.get_logger())
    stopping = []
    _on_signals(lambda: stopping.append(True))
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
        _shutdown(executor, nodes)
    return code


def arm_sim() -> int:
    """``arm_sim``: the two-link arm loop."""
    return run_system('arm', sys.argv)


def pendulum_sim() -> int:
    """``pendulum_sim``: the inverted pendulum loop."""
    return run_system('pendulum', sys.argv)


def cartpole_sim() -> int:
    """``cartpole_sim``: the cart-pole loop."""
    return run_system('cartpole', sys.argv)
