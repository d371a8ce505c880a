"""
Benchmark (not a test): one Monte Carlo study on a local Dask cluster of 1 and of 2 workers.

The study: 20,000 perturbed arms under SMC (1 kHz, RK4), 1 s each, the
robustness command's sampling.  Each worker has loaded the package and the
compiled loop before the clock starts.  Rounds alternate 1 and 2 workers so that the
machine's load drifts into both alike; prints each round, the chunk size the
study chose and the median speed-up (goal: at least 1.6x on 2 cores).  The
numbers are checked equal between the layouts.
"""

import statistics
import time

import numpy as np

from smc_control import config
from smc_control.studies.cluster import chunk_size, Engine
from smc_control.studies.robustness import study

SAMPLES = 20_000
DURATION = 1.0
ROUNDS = 2


def warm_up():
    """Load the package and the compiled loop (numba cache) in a worker, as a first chunk does."""
    from smc_control.loop.batch import simulate_batch
    simulate_batch(config.build('arm', 'smc'), [{}, {'m1': 1.1}], duration=0.01, serial=True)


def timed(cfg, workers):
    """Return (wall seconds of the study on ``workers``, its RMSE), cluster start excluded."""
    with Engine(workers, local_cluster=True) as engine:  # one worker too: a separate process
        engine.client.run(warm_up)  # on every worker: part of starting it, not of the study
        start = time.perf_counter()
        summary = study(cfg, SAMPLES, 0.2, 0, DURATION, engine=engine)
        return time.perf_counter() - start, summary['result'].rmse


def main():
    cfg = config.build('arm', 'smc')
    size = chunk_size(SAMPLES)
    print(f'{SAMPLES} samples x {DURATION:g} s, chunks of {size} '
          f'({-(-SAMPLES // size)} chunks)')
    times = {1: [], 2: []}
    reference = None
    for round_ in range(ROUNDS):
        for workers in (1, 2) if round_ % 2 == 0 else (2, 1):
            seconds, rmse = timed(cfg, workers)
            if reference is None:
                reference = rmse
            assert np.array_equal(rmse, reference, equal_nan=True), 'layouts disagree'
            times[workers].append(seconds)
            steps = SAMPLES * DURATION * cfg.run['rate'] / seconds
            print(f'round {round_ + 1}, {workers} worker(s): {seconds:.1f} s '
                  f'({steps:,.0f} trajectory-steps/s)')
    speedup = statistics.median(times[1]) / statistics.median(times[2])
    print(f'speed-up 2 workers / 1 worker: {speedup:.2f}x (goal >= 1.6x)')


if __name__ == '__main__':
    main()
