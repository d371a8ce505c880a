"""
Benchmark (not a test): the compiled loop against the compiled limit and the numpy loop.

Scenario (as issue #16 states it): the arm, SMC with a saturation boundary
layer, 1 kHz, RK4.  Single runs of 10 s, logging every period; a batch of
1,000 runs of 2 s, masses spread by 20 %.  Each round measures, one after the
other: the hand-written numba loop of ``compiled_reference.py`` (the limit),
``simulate`` and ``simulate_batch`` on the compiled loop, and both on the
numpy loop (``SMC_CONTROL_COMPILED=0``).  A compiled single run takes about
2 ms, so a round times it (and the limit) as the fastest of ``REPEATS`` calls,
made one after the other.  Prints the median of the rounds and each figure as
a share of the limit measured in the same rounds, of wall time and of the
process's CPU time (issue 23's goals: ``simulate`` end to end at least 0.8 of
the limit, the batch at least 0.9).
"""

import os
import time

import compiled_reference  # bench/, on the path of a script run from it
import numba
import numpy as np
from smc_control import config
from smc_control.loop import single
from smc_control.loop.batch import simulate_batch
from smc_control.models.two_link_arm import point_mass_p

BATCH = 1000
SINGLE_S, BATCH_S = 10.0, 2.0
ROUNDS = 5
#: calls of a compiled single run (and of the limit's) a round keeps the fastest of
REPEATS = 20


def timed(function, repeats: int = 1):
    """Return the wall and the CPU seconds (all threads) of the fastest of ``repeats`` calls."""
    best = None
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        function()
        took = np.array([time.perf_counter() - wall, time.process_time() - cpu])
        best = took if best is None or took[0] < best[0] else best
    return best


def with_numpy(function):
    os.environ['SMC_CONTROL_COMPILED'] = '0'
    try:
        return function()
    finally:
        del os.environ['SMC_CONTROL_COMPILED']


def main():
    cfg = config.build('arm', 'smc', overrides={'smc.switching': 'saturation'})
    rng = np.random.default_rng(1)
    masses = rng.uniform(0.8, 1.2, (BATCH, 2))
    plants = [{'m1': float(a), 'm2': float(b)} for a, b in masses]
    smc, plant = cfg.build_controller().params, cfg.plant
    nominal = point_mass_p(plant['m1'], plant['m2'], plant['l1'], plant['l2'])
    true_p = np.ascontiguousarray(point_mass_p(masses[:, 0], masses[:, 1], plant['l1'],
                                               plant['l2']).T)
    lam, k = np.array(smc['lambda']), np.array(smc['k'])
    limit, dt, g = cfg.run['effort_limit'], cfg.dt, plant['g']

    def reference_args(seconds):
        refs = cfg.trajectory().sample(np.arange(int(round(seconds / dt))) * dt)
        return [np.ascontiguousarray(r) for r in refs]

    single_refs, batch_refs = reference_args(SINGLE_S), reference_args(BATCH_S)
    n_single = len(single_refs[0])
    x0 = np.zeros(4)

    def ref_single():
        logs = [np.empty((n_single, 4)), np.empty((n_single, 2)), np.empty((n_single, 2))]
        compiled_reference.single(x0, *single_refs, nominal, nominal, g, lam, k,
                                  smc['boundary_layer'], dt, limit, *logs)

    def ref_batch():
        compiled_reference.batch(x0, *batch_refs, true_p, nominal, g, lam, k,
                                 smc['boundary_layer'], dt, limit, np.zeros((BATCH, 3, 2)))

    ours_single = lambda: single.simulate(cfg, duration=SINGLE_S)  # noqa: E731
    ours_batch = lambda: simulate_batch(cfg, plants, duration=BATCH_S)  # noqa: E731
    for warm in (ref_single, ref_batch, ours_single, ours_batch):  # compile, load caches
        warm()
    single_steps, batch_steps = n_single, BATCH * len(batch_refs[0])
    rates = {name: [] for name in ('limit single', 'compiled single', 'numpy single',
                                   'limit batch', 'compiled batch', 'numpy batch')}
    for round_ in range(ROUNDS):
        rates['limit single'].append(single_steps / timed(ref_single, REPEATS))
        rates['compiled single'].append(single_steps / timed(ours_single, REPEATS))
        rates['numpy single'].append(single_steps / with_numpy(lambda: timed(ours_single)))
        rates['limit batch'].append(batch_steps / timed(ref_batch))
        rates['compiled batch'].append(batch_steps / timed(ours_batch))
        if round_ < 2:  # the numpy batch takes seconds a round
            rates['numpy batch'].append(batch_steps / with_numpy(lambda: timed(ours_batch)))
    print(f'arm SMC (saturation), 1 kHz RK4; {numba.get_num_threads()} numba threads; '
          f'median of {ROUNDS} alternating rounds; shares of wall and of CPU time')
    for kind, unit in (('single', f'steps/s (10 s runs, every period logged; compiled and limit: '
                                  f'the fastest of {REPEATS} a round)'),
                       ('batch', f'trajectory-steps/s (batch of {BATCH}, 2 s)')):
        limit_rates = np.array(rates[f'limit {kind}'])
        print(f'{kind}: {unit}')
        for name in ('limit', 'compiled', 'numpy'):
            values = np.array(rates[f'{name} {kind}'])
            wall, cpu = np.median(values / limit_rates[:len(values)], axis=0)
            print(f'  {name:9s} {np.median(values[:, 0]):>13,.0f}  {100 * wall:6.1f} % wall  '
                  f'{100 * cpu:6.1f} % CPU')
    print('goals: compiled single >= 80 %, compiled batch >= 90 % of the limit')


if __name__ == '__main__':
    main()
