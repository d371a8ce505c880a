"""
Benchmark (not a test): what a user waits for, whole commands timed as processes.

Rounds alternate, so that a shared machine's load hits every command alike;
each line gives the median and range of the rounds and, where it has one, the
ratio to the baseline of the same round:

* ``smc_control --help`` against a bare ``python -c pass``;
* ``smc_control simulate --duration 10 --quiet`` (the default arm SMC run,
  warm: the compile cache filled) in the default ``auto`` mode, forced onto
  the compiled loop (``SMC_CONTROL_COMPILED=1``) and onto the numpy loop
  (``0``, the baseline);
* the first compiled run on a machine with an empty cache (cold: numba
  compiles the single-run loop), once;
* ``smc_control reproduce --jobs 2`` (every thesis scenario, 10 s each), once,
  with each scenario's time from its progress lines.
"""

import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

ROUNDS = 5
PYTHON = sys.executable
COMMAND = [PYTHON, '-m', 'smc_control.cli']


def timed(argv, env=None) -> float:
    """Return the wall seconds of one run of ``argv`` (which must succeed)."""
    start = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, env={**os.environ, **(env or {})})
    return time.perf_counter() - start


def line(name, values, baseline=None) -> str:
    """Return one result line: median and range, and the median ratio to ``baseline``."""
    text = (f'{name:<44} {statistics.median(values):7.3f} s '
            f'({min(values):.3f}-{max(values):.3f})')
    if baseline:
        ratios = [a / b for a, b in zip(values, baseline)]
        text += f'  {statistics.median(ratios):5.2f}x the baseline'
    return text


def main():
    simulate = COMMAND + ['simulate', '--duration', '10', '--quiet']
    cases = {
        'python -c pass (baseline of --help)': ([PYTHON, '-c', 'pass'], None),
        'smc_control --help': (COMMAND + ['--help'], None),
        'simulate 10 s, numpy loop (baseline)': (simulate, {'SMC_CONTROL_COMPILED': '0'}),
        'simulate 10 s, default (auto)': (simulate, None),
        'simulate 10 s, compiled loop': (simulate, {'SMC_CONTROL_COMPILED': '1'}),
    }
    for argv, env in cases.values():  # warm-up: page cache, compile cache
        timed(argv, env)
    times = {name: [] for name in cases}
    for _ in range(ROUNDS):
        for name, (argv, env) in cases.items():
            times[name].append(timed(argv, env))
    names = list(cases)
    print(line(names[0], times[names[0]]))
    print(line(names[1], times[names[1]], times[names[0]]))
    print(line(names[2], times[names[2]]))
    for name in names[3:]:
        print(line(name, times[name], times[names[2]]))

    with tempfile.TemporaryDirectory() as cache:
        cold = timed(simulate, {'SMC_CONTROL_COMPILED': '1', 'XDG_CACHE_HOME': cache,
                                'NUMBA_CACHE_DIR': ''})
    print(line('simulate 10 s, compiled, empty cache (cold)', [cold]))

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / 'reproduce'
        start = time.perf_counter()
        done = subprocess.run(COMMAND + ['reproduce', '--out', str(out), '--jobs', '2'],
                              check=True, capture_output=True, text=True)
        print(line('reproduce --jobs 2 (every scenario, 10 s)', [time.perf_counter() - start]))
        for text in done.stderr.splitlines():
            if text.startswith('['):
                print('   ', text)


if __name__ == '__main__':
    main()
