"""
Benchmark (not a test): offline closed-loop speed against a scipy solve_ivp loop.

Scenario: the arm, SMC with a boundary layer, 1 kHz control, 5 s.  The
baseline is the straightforward scipy version of the same loop: one
``solve_ivp`` call (RK45) per control period with the effort held, its
tolerance tightened until its final-state error against a fine reference is
no worse than the fixed-step RK4 loop's.  Prints control steps per second of
both and their ratio (goal: at least 5x).
"""

import time

import numpy as np
from scipy.integrate import solve_ivp

from smc_control import config, simulation

DURATION = 5.0


def ours(cfg):
    start = time.perf_counter()
    result = simulation.simulate(cfg, duration=DURATION)
    elapsed = time.perf_counter() - start
    final = simulation.PlantIntegrator(cfg.system.build_model(cfg.plant), cfg.dt, 1,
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
    state, our_rate = ours(cfg)
    our_error = np.abs(state - reference).max()
    print(f'RK4 loop: {our_rate:,.0f} control steps/s, final-state error {our_error:.2e}')
    for rtol in (1e-6, 1e-8, 1e-10):
        x, rate = scipy_loop(cfg, rtol, duration=1.0)
        error = np.abs(x - simulation.simulate(fine, duration=1.0).state[-1]).max()
        print(f'  solve_ivp rtol {rtol:g}: {rate:,.0f} steps/s (1 s run)')
        if error <= our_error or rtol == 1e-10:
            break
    x, scipy_rate = scipy_loop(cfg, rtol)
    scipy_error = np.abs(x - reference).max()
    print(f'solve_ivp loop (rtol {rtol:g}): {scipy_rate:,.0f} control steps/s, '
          f'final-state error {scipy_error:.2e}')
    print(f'ratio: {our_rate / scipy_rate:.1f}x (goal >= 5x)')


if __name__ == '__main__':
    main()
