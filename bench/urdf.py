"""
Benchmark (not a test): the closed loop through Pinocchio, and the UR5e's tracking figures.

1. Loop speed: the thesis arm (SMC, 1 kHz, 3 s) through the analytic model and
   through ``thesis_arm.urdf`` and Pinocchio, in alternating rounds; prints
   control steps per second of each and their ratio, plus the UR5e's rate.
   Beside each URDF loop, in the same rounds, the floor its Pinocchio calls
   set: the four ABA calls (one per RK4 stage) and the one RNEA call (the
   controller's inverse dynamics) of a period and nothing else, on the same
   models; the loop's share of that floor is the goal's measure (issue 23:
   at least 0.5).  Each loop runs on the numpy loop and on the compiled one
   (which reaches Pinocchio through ``models.pinocchio_bridge``).  Also in the
   same rounds, the least Python any loop can put around those calls: the
   law and the RK4 stage sums written out in numpy, with nothing logged,
   checked or saturated per joint rating, and no friction.
2. The UR5e of ``config/ur5e.yaml`` (20 % heavier than the controllers' model,
   Coulomb friction) under SMC and RBF-SMC, 10 s offline: tracking RMSE over
   t >= 2 s, peak torque and chattering (total variation of the torque per
   second) per joint.
"""

import os
import time

import numpy as np

from smc_control import config
from smc_control.analysis import metrics
from smc_control.loop import single

ROUNDS = 5
UR5E = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                    'ur5e.yaml')


def rate(cfg, duration, loop):
    """Return control steps/s of a run on ``loop``: '0' the numpy loop, '1' the compiled one."""
    os.environ['SMC_CONTROL_COMPILED'] = loop
    start = time.perf_counter()
    result = single.simulate(cfg, duration=duration)
    return len(result.time) / (time.perf_counter() - start)


def pinocchio_pair(cfg):
    """Return Pinocchio's (model, data) of the simulated plant and of the nominal one, and n."""
    from smc_control.models.urdf_arm import UrdfArm
    plant = UrdfArm.from_params(cfg.simulated_plant())
    nominal = UrdfArm.from_params(cfg.plant, nominal=True)
    return (plant.models[0], plant.datas[0]), (nominal.models[0], nominal.datas[0]), \
        plant.n_joints


def floor_rate(cfg, periods):
    """Return periods/s of a period's Pinocchio calls alone: 4 ABA (plant), 1 RNEA (law)."""
    import pinocchio
    (model, data), (nominal_model, nominal_data), n = pinocchio_pair(cfg)
    q, dq, tau = np.full(n, 0.1), np.full(n, 0.2), np.full(n, 0.3)
    aba, rnea = pinocchio.aba, pinocchio.rnea
    start = time.perf_counter()
    for _ in range(periods):
        rnea(nominal_model, nominal_data, q, dq, tau)
        aba(model, data, q, dq, tau)
        aba(model, data, q, dq, tau)
        aba(model, data, q, dq, tau)
        aba(model, data, q, dq, tau)
    return periods / (time.perf_counter() - start)


def least_python_rate(cfg, periods):
    """Return periods/s of SMC (boundary layer) and RK4 around the same calls, nothing else."""
    import pinocchio
    (model, data), (nominal_model, nominal_data), n = pinocchio_pair(cfg)
    aba, rnea = pinocchio.aba, pinocchio.rnea
    gains = cfg.build_controller().params
    lam, k = np.array(gains['lambda']), np.array(gains['k'])
    layer, limit = gains['boundary_layer'], cfg.run['effort_limit']
    h = cfg.dt
    half, sixth = 0.5 * h, h / 6.0
    rp, rv, ra = cfg.trajectory().sample(np.arange(periods) * h)
    q, dq = np.zeros(n), np.zeros(n)
    start = time.perf_counter()
    for j in range(periods):
        de = rv[j] - dq
        acc = ra[j] + lam * de + k * np.clip((lam * (rp[j] - q) + de) / layer, -1.0, 1.0)
        u = np.clip(rnea(nominal_model, nominal_data, q, dq, acc), -limit, limit)
        a1 = aba(model, data, q, dq, u)
        v2 = dq + half * a1
        a2 = aba(model, data, q + half * dq, v2, u)
        v3 = dq + half * a2
        a3 = aba(model, data, q + half * v2, v3, u)
        v4 = dq + h * a3
        a4 = aba(model, data, q + h * v3, v4, u)
        q = q + sixth * (dq + 2.0 * v2 + 2.0 * v3 + v4)
        dq = dq + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return periods / (time.perf_counter() - start)


def loop_speed():
    analytic = config.build('arm', 'smc')
    through_urdf = config.build('urdf', 'smc', overrides={'plant.urdf': 'thesis_arm'})
    ur5e = config.build('urdf', 'smc', params_files=[UR5E])
    urdfs = {'thesis_arm.urdf (Pinocchio)': through_urdf, 'ur5e.urdf (Pinocchio)': ur5e}
    runs = {'analytic arm': analytic, **urdfs}
    loops = {'0': 'numpy loop', '1': 'compiled loop'}
    rate(analytic, 0.01, '1')  # numba and the cached loop loaded before the rounds
    rates = {(name, loop): [] for name in runs for loop in loops}
    floors = {name: [] for name in urdfs}
    least = {name: [] for name in urdfs}
    for _ in range(ROUNDS):
        for name, cfg in runs.items():
            for loop in loops:
                rates[name, loop].append(rate(cfg, 3.0, loop))
            if name in floors:
                floors[name].append(floor_rate(cfg, 3000))
                least[name].append(least_python_rate(cfg, 3000))
    print(f'loop speed, SMC at 1 kHz, 3 s runs, median of {ROUNDS} alternating rounds:')
    for loop, label in loops.items():
        base = np.median(rates['analytic arm', loop])
        for name in runs:
            values = rates[name, loop]
            print(f'  {label:13s} {name:30s} {np.median(values):9,.0f} steps/s  '
                  f'({np.median(values) / base:.2f}x the analytic arm)')
    print('the URDF loops against the floor their Pinocchio calls set from Python (4 ABA + 1 '
          'RNEA a period, same rounds; issue 23: at least 0.5):')
    for name, values in floors.items():
        shares = ', '.join(f'{label} {np.median(np.array(rates[name, loop]) / values):.2f}'
                           for loop, label in loops.items())
        print(f'  {name:30s} floor {np.median(values):9,.0f} periods/s; {shares} of it')
    print('the least Python around the same calls (the law and RK4 in numpy, nothing else):')
    for name, values in least.items():
        share = np.median(np.array(values) / np.array(floors[name]))
        ours = np.median(np.array(rates[name, '0']) / np.array(values))
        print(f'  {name:30s} {np.median(values):9,.0f} periods/s, {share:.2f} of the floor; '
              f'the numpy loop reaches {ours:.2f} of it')


def ur5e_figures():
    for controller in ('smc', 'rbf_smc'):
        cfg = config.build('urdf', controller, params_files=[UR5E])
        result = single.simulate(cfg, duration=10.0)
        late = result.time >= 2.0
        error = result.ref_position - result.position()
        print(f'\nUR5e, {controller}, 10 s (RMSE over t >= 2 s):')
        print(f'  {"joint":20s} {"RMSE [rad]":>11s} {"peak [N m]":>11s} '
              f'{"chattering [N m/s]":>19s}')
        for j, joint in enumerate(cfg.system.joint_names):
            rmse = metrics.rmse(error[late, j], result.time[late])
            peak = np.abs(result.effort[:, j]).max()
            chattering = metrics.total_variation_rate(result.effort[:, j], result.time)
            print(f'  {joint:20s} {rmse:11.3e} {peak:11.2f} {chattering:19.4g}')


if __name__ == '__main__':
    loop_speed()
    ur5e_figures()
