"""
Benchmark (not a test): offline closed-loop speed against a scipy solve_ivp loop.

Scenario: the arm, SMC with a boundary layer, 1 kHz control, 5 s.  The
baseline is the straightforward scipy version of the same loop: one
``solve_ivp`` call (RK45) per control period with the effort held, its
tolerance tightened until its final-state error against a fine reference is
no worse than the fixed-step RK4 loop's.  Prints control steps per second of
both and their ratio (goal: at least 5x), from alternating rounds of the two
loops so that load changes on a shared machine hit both alike.
"""

import time

import numpy as np
from scipy.integrate import solve_ivp

from smc_control import config
from smc_control.loop import single
from smc_control.loop.plant import PlantIntegrator

DURATION = 5.0
ROUNDS = 7


def ours(cfg, duration=DURATION):
    start = time.perf_counter()
    result = single.simulate(cfg, duration=duration)
    elapsed = time.perf_counter() - start
    final = PlantIntegrator(cfg.system.build_model(cfg.plant), cfg.dt, 1,
                            result.state[-1], np.inf)
    final.step(result.effort[-1])
    return final.state, len(result.time) / elapsed


def scipy_loop(cfg, rtol, duration=DURATION):
    model = cfg.system.build_model(cfg.plant)
    controller = cfg.build_controller()
    trajectory = cfg.trajectory()
    x = np.array(cfg.run['initial_state'], dtype=float)
    steps = int(round(duration * cfg.run['rate']))
    start = time.perf_counter()
    for k in range(steps):
        t = k * cfg.dt
        u, _ = controller.update(t, x, trajectory(t))
        u = np.clip(u, -cfg.run['effort_limit'], cfg.run['effort_limit'])
        x = solve_ivp(lambda tt, xx: model.derivative(tt, xx, u), (t, t + cfg.dt), x,
                      rtol=rtol, atol=rtol * 1e-2).y[:, -1]
    return x, steps / (time.perf_counter() - start)


def main():
    cfg = config.build('arm', 'smc', overrides={'smc.switching': 'saturation'})
    fine = config.build('arm', 'smc',
                        overrides={'smc.switching': 'saturation', 'substeps': 50})
    reference, _ = ours(fine)
    state, _ = ours(cfg)
    our_error = np.abs(state - reference).max()
    print(f'RK4 loop: final-state error {our_error:.2e} after {DURATION:g} s')
    short, _ = ours(fine, duration=1.0)
    for rtol in (1e-6, 1e-8, 1e-10):
        x, _ = scipy_loop(cfg, rtol, duration=1.0)
        error = np.abs(x - short).max()
        print(f'  solve_ivp rtol {rtol:g}: error {error:.2e} after 1 s')
        if error <= our_error or rtol == 1e-10:
            break
    x, _ = scipy_loop(cfg, rtol)
    print(f'solve_ivp loop at rtol {rtol:g}: final-state error '
          f'{np.abs(x - reference).max():.2e} after {DURATION:g} s')
    # the machine is shared: alternate the two loops and pair each round's rates
    our_rates, scipy_rates = [], []
    for _ in range(ROUNDS):
        our_rates.append(ours(cfg, duration=1.0)[1])
        scipy_rates.append(scipy_loop(cfg, rtol, duration=1.0)[1])
    ratios = np.array(our_rates) / np.array(scipy_rates)
    print(f'RK4 loop: {np.median(our_rates):,.0f} control steps/s (median of {ROUNDS} rounds)')
    print(f'solve_ivp loop: {np.median(scipy_rates):,.0f} control steps/s')
    print(f'ratio: {np.median(ratios):.1f}x median of paired rounds, range '
          f'{ratios.min():.1f} to {ratios.max():.1f} (goal >= 5x)')


if __name__ == '__main__':
    main()
