"""
Benchmark (not a test): the batched simulator against the single-run simulator.

A batch of 1,000 arm runs (SMC with a boundary layer, 1 kHz, RK4, masses
spread by 20 %) against single runs of the same scenario; prints
trajectory-steps per second of both and their ratio (goal: at least 50x).
"""

import time

import numpy as np

from smc_control import config, simulation
from smc_control.batch import simulate_batch

BATCH = 1000
DURATION = 2.0


def main():
    cfg = config.build('arm', 'smc', overrides={'smc.switching': 'saturation'})
    rng = np.random.default_rng(1)
    plants = [{'m1': float(a), 'm2': float(b)} for a, b in rng.uniform(0.8, 1.2, (BATCH, 2))]
    start = time.perf_counter()
    result = simulate_batch(cfg, plants, duration=DURATION)
    batch_rate = BATCH * DURATION * cfg.run['rate'] / (time.perf_counter() - start)
    singles = 5
    start = time.perf_counter()
    for plant in plants[:singles]:
        simulation.simulate(cfg.with_true_plant(plant), duration=DURATION)
    single_rate = singles * DURATION * cfg.run['rate'] / (time.perf_counter() - start)
    print(f'batch of {BATCH}: {batch_rate:,.0f} trajectory-steps/s '
          f'({int(result.diverged.sum())} diverged)')
    print(f'single runs:    {single_rate:,.0f} trajectory-steps/s')
    print(f'ratio: {batch_rate / single_rate:.0f}x (goal >= 50x)')


if __name__ == '__main__':
    main()
