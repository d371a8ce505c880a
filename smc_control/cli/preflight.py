"""Pre-flight checks of the command line: will a run fit this machine before it starts."""

import os
import shutil
from typing import Optional

from ..config import RunConfig
from ..loop.plant import stage_stride
from ..loop.single import steps_of


def _available_memory() -> int:
    """Return the memory this process may still take [bytes] (MemAvailable, else free RAM)."""
    try:
        with open('/proc/meminfo') as meminfo:
            for line in meminfo:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf('SC_AVPHYS_PAGES') * os.sysconf('SC_PAGE_SIZE')


#: what one worker process of a study may take: a reproduce worker reaches about 280 MB
PROCESS_BYTES = 300 * 2**20
#: worker processes per core beyond which more only queue for the cores
PROCESSES_PER_CORE = 4


def process_limit() -> int:
    """Return how many worker processes this machine can hold: its memory, its cores."""
    cores = os.cpu_count() or 1
    return max(1, min(PROCESSES_PER_CORE * cores, _available_memory() // PROCESS_BYTES))


def check_processes(count: int, flag: str) -> None:
    """Raise ValueError (one line) unless ``count`` worker processes fit this machine."""
    limit = process_limit()
    if not 1 <= count <= limit:
        raise ValueError(f'{flag} must be in [1, {limit}] on this machine ({os.cpu_count()} '
                         f'cores, {_available_memory() / 2**30:.3g} GiB available, about '
                         f'{PROCESS_BYTES // 2**20} MB a process); got {count}')


def check_affordable(config: RunConfig, bag: Optional[str] = None,
                     duration: Optional[float] = None, continuous: bool = False) -> None:
    """
    Raise ValueError (one line) unless a run of ``config`` fits this machine.

    A run needs at least one control period, its arrays (one row of
    :class:`SimulationResult` per step) in memory, and, when recorded, room for
    its bag on the destination's file system (sized from one step's messages).
    A continuous run also holds its reference at every half RK4 step.
    """
    steps = steps_of(config, duration)
    seconds = steps * config.dt
    if steps < 1:
        raise ValueError(f'a run needs at least one control period ({config.dt:g} s); '
                         'duration 0 (until stopped) is for the ROS nodes')
    n_states = len(config.run['initial_state'])
    n_inputs = config.system.n_inputs
    n_joints = len(config.system.joint_names)
    labels = tuple(config.build_controller().labels)
    # time, state, command, effort, three reference arrays, internals: float64 each
    row = 8 * (1 + n_states + 2 * n_inputs + 3 * n_joints + len(labels))
    if continuous:  # the reference's three arrays at every half RK4 step (plant.stage_times)
        row += 8 * 3 * n_joints * stage_stride(config.run['substeps'])
    need, have = steps * row, _available_memory()
    if need > have // 2:
        raise ValueError(f'a {seconds:g} s run at {config.run["rate"]:g} Hz ({steps} steps) '
                         f'needs {need / 2**30:.3g} GiB of memory; '
                         f'{have / 2**30:.3g} GiB are available')
    if bag:
        from ..bag import writer  # the bag libraries, only for a run that records
        per_step = writer.StepRecord(config, labels).bytes_per_step()
        parent = os.path.dirname(os.path.abspath(bag))
        free = shutil.disk_usage(parent).free if os.path.isdir(parent) else None
        if free is not None and steps * per_step > free:
            raise ValueError(f'the bag of a {seconds:g} s run needs about '
                             f'{steps * per_step / 2**30:.3g} GiB; {parent} has '
                             f'{free / 2**30:.3g} GiB free')
