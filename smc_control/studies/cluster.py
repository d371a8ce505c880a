"""
Where a study's batches run: in this process, or on a Dask cluster.

A study (``robustness``, ``tune``) splits its members into chunks of the
batched simulator.  The chunk size depends on the number of members alone
(:func:`chunk_size`), and a member's result does not depend on which batch it
runs in, so a study gives the same numbers in one process, on a local cluster
and on a remote one.  :class:`Engine` runs the chunks here (one worker), on a
local Dask cluster of worker processes (``workers`` > 1) or on an existing
cluster (``scheduler``: the address ``dask scheduler`` prints).

What crosses the network: the run configuration and each chunk's plant and
gain overrides go out; each member's metrics and the chunk's error-envelope
sums come back, never trajectories.  A worker that dies mid-study costs the
chunks it held: the scheduler runs them again on another worker (up to its
``distributed.scheduler.allowed-failures`` times, 3 by default).
"""

import contextlib
import logging
import math
import os
import re
import signal
import threading
import time
from typing import Callable, List, Optional, Sequence

from ..loop.batch import simulate_batch
from ..loop.results import BatchResult, merge

#: members per chunk at least (a smaller batch spends its time on per-chunk costs: Python in
#: the numpy loop, packing and shipping in the compiled one)
MIN_CHUNK = 500
#: chunks a large study is split into at most: enough to balance workers, few enough that
#: each is worth shipping
MAX_CHUNKS = 16
#: seconds to wait for a scheduler to answer (and a margin for the handshake after it)
CONNECT_TIMEOUT, CONNECT_MARGIN = 5, 5
#: seconds a closing client or local cluster is given before its processes are terminated
CLOSE_TIMEOUT = 5
#: seconds without a finished chunk after which a study on a cluster gives up, by default
STALL_TIMEOUT = 300.0
#: seconds between looks at a cluster that has nothing finished
POLL_SECONDS = 1.0
_ADDRESS = re.compile(r'^(tcp|tls|inproc|ucx|ws|wss)://[\w.\-\[\]:]+$|^[\w.\-]+:\d{1,5}$')


class ClusterError(RuntimeError):
    """A Dask cluster could not be started or reached."""


def chunk_size(members: int) -> int:
    """Return the members per chunk of a study of ``members`` (not of the workers)."""
    return max(1, min(members, max(MIN_CHUNK, math.ceil(members / MAX_CHUNKS))))


def chunks(items: Sequence, size: int) -> List[Sequence]:
    """Split ``items`` into consecutive chunks of ``size`` (the last may be shorter)."""
    return [items[start:start + size] for start in range(0, len(items), size)]


class Engine:
    """Run a study's chunks here, on a local Dask cluster, or on a running one."""

    def __init__(self, workers: int = 1, scheduler: Optional[str] = None,
                 local_cluster: Optional[bool] = None, stall_timeout: float = STALL_TIMEOUT,
                 say: Callable[[str], None] = print):
        """
        Start a local cluster of ``workers`` processes or connect to ``scheduler``.

        A local cluster is started when ``local_cluster`` says so (by default
        for more than one worker); otherwise the chunks run in this process.
        On a cluster, a study gives up (ClusterError) when no chunk is done for
        ``stall_timeout`` seconds; ``say`` tells what it waits for meanwhile.
        """
        self.client = self._cluster = None
        self._worker_pids = []
        self.workers = workers
        self.stall_timeout = stall_timeout
        self.say = say
        if local_cluster is None:
            local_cluster = workers > 1
        if scheduler is None and not local_cluster:
            return
        try:
            from distributed import Client, LocalCluster
        except ImportError as error:  # pragma: no cover - a requirement of the package
            raise ClusterError(f'Dask is not installed ({error}); pip install distributed')
        if scheduler is not None:
            if not _ADDRESS.match(scheduler):
                raise ClusterError(f'--scheduler {scheduler[:200]!r} is not a scheduler '
                                   'address (tcp://HOST:PORT, as dask scheduler prints it)')
            self.client = _connect(Client, scheduler, stall_timeout)
            self.workers = self.worker_count()
        else:
            # the workers' own log lines are silenced: a chunk that fails reaches the client
            # as its exception, and a stopped study's workers log their scheduler's end
            with _deferred_interrupts() as caught:
                self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                             processes=True, dashboard_address=':0',
                                             silence_logs=logging.CRITICAL)
                self.client = Client(self._cluster)
                # the nannies' workers are not this process's children: kept to end them
                self._worker_pids = list(self.client.run(os.getpid).values())
            if caught:  # interrupted while it started: end it, then take the interruption
                self.close()
                signal.raise_signal(caught[0])

    def describe(self) -> str:
        """Say where the chunks run."""
        if self.client is None:
            return 'in this process'
        where = 'a local cluster' if self._cluster is not None else \
            f'the scheduler {self.client.scheduler.address}'
        return f'on {self.workers} worker(s) of {where}'

    def run(self, function: Callable, items: Sequence, sizes: Sequence[int],
            progress: Optional[Callable[[float], None]] = None) -> list:
        """
        Return ``[function(*item) for item in items]``, in order.

        ``sizes`` weighs each item for ``progress`` (its share of the work).
        """
        total = float(sum(sizes)) or 1.0
        if self.client is None:
            results, done = [], 0.0
            for item, size in zip(items, sizes):
                results.append(function(*item, progress=_within(progress, done, size, total)))
                done += size
            return results
        futures = [self.client.submit(function, *item, pure=False) for item in items]
        weight = {future.key: size for future, size in zip(futures, sizes)}
        self._wait(futures, weight, total, progress)
        return self.client.gather(futures)

    def worker_count(self) -> int:
        """Return how many workers the cluster has now."""
        return len(self.client.scheduler_info(n_workers=-1)['workers'])

    def _wait(self, futures, weight, total, progress) -> None:
        """
        Wait until every future is done, reporting progress; give up after a stall.

        A stall is ``stall_timeout`` seconds in which no chunk finished; while
        the cluster has no worker, one line says so (and when workers come back).
        A chunk that failed raises when its result is gathered.
        """
        from distributed import wait
        pending, done = set(futures), 0.0
        last = time.monotonic()
        waiting_said = False
        while pending:
            try:
                finished = wait(list(pending), timeout=min(POLL_SECONDS, self.stall_timeout),
                                return_when='FIRST_COMPLETED').done
            except TimeoutError:  # distributed's way of saying: none of them yet
                finished = set()
            now = time.monotonic()
            if finished:
                pending -= finished
                done += sum(weight[future.key] for future in finished)
                last = now
                if progress:
                    progress(done / total)
                if not waiting_said:
                    continue  # going well: no need to ask the scheduler for its workers
            workers = self.worker_count()
            if workers == 0 and not waiting_said:
                self.say(f'waiting for workers: the cluster has none; giving up after '
                         f'{self.stall_timeout:g} s without one chunk done (--stall-timeout)')
            elif workers and waiting_said:
                self.say(f'{workers} worker(s) joined; going on')
            waiting_said = workers == 0
            if now - last > self.stall_timeout:
                raise ClusterError(f'no chunk finished in {self.stall_timeout:g} s '
                                   f'(--stall-timeout); the cluster has {workers} worker(s) '
                                   f'and {len(pending)} of {len(futures)} chunks to go')

    def close(self) -> None:
        """
        Close the client and the local cluster (idempotent), and end the cluster's processes.

        A worker busy in a compiled loop does not answer the cluster's request to
        stop (an interrupted study), so whatever is left of it is terminated: no
        process outlives the command.
        """
        client, cluster, self.client, self._cluster = self.client, self._cluster, None, None
        if client is not None:
            client.close(timeout=CLOSE_TIMEOUT)
        if cluster is None:
            return
        import multiprocessing
        try:
            cluster.close(timeout=CLOSE_TIMEOUT)
        except Exception:  # a cluster interrupted while it started: its processes end below
            pass
        for child in multiprocessing.active_children():
            child.terminate()
            child.join(timeout=CLOSE_TIMEOUT)
        for pid in self._worker_pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass  # gone already, as it should be
        # distributed closes every cluster not closed again at exit, and prints a traceback
        # for one interrupted while it started: this one is closed
        from distributed.core import Status
        cluster.status = Status.closed

    def __enter__(self):
        """Use as a context manager."""
        return self

    def __exit__(self, *exc):
        """Close on the way out."""
        self.close()


@contextlib.contextmanager
def _deferred_interrupts():
    """
    Hold SIGINT and SIGTERM back while a local cluster starts; yield the ones that came.

    Interrupted half-way, distributed can neither use nor close a cluster (its
    own exit hook then prints a traceback); so the signal waits until the
    cluster is whole, which the caller then closes before taking the signal.
    """
    caught = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return
    wanted = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum))
                for sig in wanted}
    try:
        yield caught
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _connect(client_type, scheduler: str, stall_timeout: float = STALL_TIMEOUT):
    """
    Return a client of ``scheduler``, or raise ClusterError in one line.

    The client is made in a thread of its own, with CONNECT_TIMEOUT (or
    ``stall_timeout`` where that is shorter), and waited for at most that and
    a margin: a peer that accepts the connection and never answers would hold
    ``Client()`` itself for ever.  A peer that answers with what no scheduler
    sends (garbage, a frame of 2^62 bytes) is refused too.
    """
    outcome = {}
    timeout = min(CONNECT_TIMEOUT, stall_timeout)
    wait = timeout + min(CONNECT_MARGIN, timeout)

    def attempt():
        try:
            outcome['client'] = client_type(scheduler, timeout=timeout)
        except BaseException as error:  # reported below, whatever the peer made it raise
            outcome['error'] = error
    thread = threading.Thread(target=attempt, name='dask-connect', daemon=True)
    thread.start()
    thread.join(wait)
    if thread.is_alive():
        raise ClusterError(f'the Dask scheduler at {scheduler} accepted the connection but '
                           f'did not answer in {wait:g} s')
    error = outcome.get('error')
    if isinstance(error, (OSError, TimeoutError)):
        raise ClusterError(f'cannot reach the Dask scheduler at {scheduler}: {error}')
    if error is not None:
        text = ' '.join(str(error).split())[:200] or type(error).__name__
        raise ClusterError(f'{scheduler} answered as no Dask scheduler does '
                           f'({type(error).__name__}: {text})')
    return outcome['client']


def _within(progress, done, size, total):
    if progress is None:
        return None
    return lambda fraction: progress((done + fraction * size) / total)


def run_chunk(config, plants, gains, options: dict, progress=None) -> BatchResult:
    """
    Simulate one chunk (on a worker); return its metrics, no trajectories.

    On a Dask worker the chunk keeps to the worker's thread: the worker
    process is the unit of parallelism there, and its threads may run
    several chunks at once.
    """
    return simulate_batch(config, plants, gains, record=False, progress=progress,
                          serial=_on_worker(), **options)


def _on_worker() -> bool:
    """Return whether this code runs in a Dask worker's task."""
    try:
        from distributed import get_worker
        get_worker()
    except (ImportError, ValueError):
        return False
    return True


def simulate_study(engine: Optional[Engine], config, plants: Sequence[dict],
                   gains: Sequence[dict] = (), progress=None, **options) -> BatchResult:
    """
    Simulate every member of a study in chunks on ``engine`` (None: here, one batch a chunk).

    ``plants`` and ``gains`` are per-member overrides as in ``simulate_batch``
    (either may be empty); ``options`` are its keyword arguments.
    """
    size = max(len(plants), len(gains), 1)
    plants = list(plants) or [{}] * size
    gains = list(gains) or [{}] * size
    step = chunk_size(size)
    items = [(config, p, g, options) for p, g in zip(chunks(plants, step), chunks(gains, step))]
    sizes = [len(item[1]) for item in items]
    results = (engine or Engine()).run(run_chunk, items, sizes, progress)
    return results[0] if len(results) == 1 else merge(results)
