"""
Reproduce thesis chapter 5: every scenario, its tables and figures, beside the published values.

``smc_control reproduce [--out DIR] [--jobs N] [--duration S]`` runs each
scenario offline (thesis parameters where the thesis states them, the
documented defaults of ``systems`` and the controllers where it does not),
writes a bag and the figures per scenario, a chattering study on the arm, and
``REPORT.md``: each thesis table with our values (standard and thesis-style
response definitions, ``analysis.response``) beside the published ones, then
the full metric set and the comparisons the thesis draws.
"""

from concurrent.futures import as_completed, ProcessPoolExecutor
from dataclasses import dataclass, field
import os
import sys
from typing import Dict, List

import numpy as np

from .analysis.report import format_value as _fmt

#: published values: {table: {(joint, 'actual'|'desired'): {figure: value}}}
THESIS_TABLES = {
    '5.2': ('arm_smc', {
        ('joint1', 'actual'): (0.02134, 0.1524, 0.4113, 17.9),
        ('joint1', 'desired'): (0.03665, 0.3618, 0.5031, 0.0),
        ('joint2', 'actual'): (0.1969, 0.7317, 0.9231, 14.53),
        ('joint2', 'desired'): (0.2018, 0.8579, 0.9978, 0.0)}),
    '5.4': ('arm_rbf_smc', {
        ('joint1', 'actual'): (0.01874, 0.1224, 0.3216, 14.18),
        ('joint1', 'desired'): (0.02265, 0.3103, 0.3031, 0.0),
        ('joint2', 'actual'): (0.1472, 0.6283, 0.8163, 12.44),
        ('joint2', 'desired'): (0.1524, 0.7152, 0.8816, 0.0)}),
    '5.5': ('arm_computed_torque', {
        ('joint1', 'actual'): (0.000124, 0.3241, 0.4705, None),
        ('joint1', 'desired'): (0.03036, 0.3448, 0.4901, None),
        ('joint2', 'actual'): (0.0000241, 0.8105, 0.9803, None),
        ('joint2', 'desired'): (0.2018, 0.8401, 1.006, None)}),
}
ARM_FIGURES = ('delay_time', 'rise_time', 'peak_time', 'overshoot_pct')
#: Tables 5.6 and 5.7 give cart position and velocity (Figures 5.17, 5.18, 5.21, 5.23)
CART_TABLES = {
    '5.6': ('cartpole_smc', {'position': (1.37, 1.71, 2.0, 5.8, 1.1),
                             'velocity': (0.5, 0.63, 0.85, 4.18, 5.41)}),
    '5.7': ('cartpole_rbf_smc', {'position': (1.37, 1.73, 2.09, 5.46, 1.1),
                                 'velocity': (0.49, 0.65, 0.88, 4.35, 5.20)}),
}
CART_FIGURES = ('delay_time', 'rise_time', 'peak_time', 'settling_time', 'overshoot_pct')


@dataclass(frozen=True)
class Scenario:
    """One run of the reproduction."""

    name: str
    system: str
    controller: str
    section: str
    overrides: Dict[str, object] = field(default_factory=dict)
    study: bool = False


SCENARIOS = (
    Scenario('arm_smc', 'arm', 'smc', '5.1.1 SMC, point-mass arm (3.55)'),
    Scenario('arm_rbf_smc', 'arm', 'rbf_smc', '5.1.2 RBF-SMC, Liu arm with friction and '
             'disturbance (3.81-3.85)'),
    Scenario('arm_computed_torque', 'arm', 'computed_torque', '5.1.3 feedback linearization'),
    Scenario('arm_backstepping', 'arm', 'backstepping', 'backstepping SMC on the arm'),
    Scenario('pendulum_smc', 'pendulum', 'smc', '5.2.1 backstepping SMC (4.14-4.23)'),
    Scenario('pendulum_rbf_smc', 'pendulum', 'rbf_smc', '5.2.2 RBF adaptive backstepping '
             '(4.24-4.47)'),
    Scenario('cartpole_smc', 'cartpole', 'smc', 'cart-pole SMC, nonlinear model (4.10-4.11)'),
    Scenario('cartpole_smc_linear', 'cartpole', 'smc', 'cart-pole SMC, linearized model '
             '(4.12-4.13)', {'plant.linear': True}),
    Scenario('cartpole_rbf_smc', 'cartpole', 'rbf_smc', 'cart-pole RBF-SMC, nonlinear'),
    Scenario('cartpole_rbf_smc_linear', 'cartpole', 'rbf_smc', 'cart-pole RBF-SMC, linearized',
             {'plant.linear': True}),
    Scenario('cartpole_smc_disturbed', 'cartpole', 'smc', 'cart-pole SMC, 1 N disturbance',
             {'plant.disturbance': True}),
    Scenario('cartpole_rbf_smc_disturbed', 'cartpole', 'rbf_smc', 'cart-pole RBF-SMC, 1 N '
             'disturbance', {'plant.disturbance': True}),
)
STUDY = tuple(
    Scenario(f'chattering_{label}', 'arm', 'smc', f'arm SMC, {label}',
             dict(overrides, **{'plant.model': 'p_vector', 'plant.friction': True,
                                'plant.disturbance': True}), study=True)
    for label, overrides in (
        ('sign', {'smc.switching': 'sign'}),
        ('layer_0.01', {'smc.switching': 'saturation', 'smc.boundary_layer': 0.01}),
        ('layer_0.05', {'smc.switching': 'saturation', 'smc.boundary_layer': 0.05}),
        ('layer_0.2', {'smc.switching': 'saturation', 'smc.boundary_layer': 0.2}),
        ('tanh_0.05', {'smc.switching': 'tanh', 'smc.boundary_layer': 0.05}),
        ('super_twisting', {'smc.switching': 'super_twisting'})))


def run_scenario(scenario: Scenario, out: str, duration: float) -> dict:
    """Simulate, record, analyze and plot one scenario; return its summary."""
    from .analysis import report
    from .analysis.plots import plot_run
    from .bag.reader import read_run
    from .bag.writer import write_result
    from .config import build
    from .simulation import simulate
    config = build(scenario.system, scenario.controller, overrides=dict(scenario.overrides))
    result = simulate(config, duration=duration)
    bag = os.path.join(out, 'bags', scenario.name)
    write_result(result, bag)
    run = read_run(bag)
    analyzed = report.analyze(run)
    figures = [] if scenario.study else plot_run(run, os.path.join(out, 'figures',
                                                                   scenario.name))
    thesis_style = {}
    segment = analyzed['segments'][0]
    from .analysis import metrics, response
    half = run.time >= duration / 2
    steady = {'rmse': [metrics.rmse(run.error[half, j], run.time[half])
                       for j in range(len(run.joint_names))],
              'chattering': [metrics.total_variation_rate(run.effort[half, i], run.time[half])
                             for i in range(run.effort.shape[1])]}
    for j, joint in enumerate(run.joint_names):
        time, desired, actual = run.time, run.ref_position[:, j], run.position[:, j]
        signals = {'actual': actual, 'desired': desired}
        if scenario.system == 'cartpole':
            signals = {'position': actual, 'velocity': run.velocity[:, j]}
        initial, target, end = response.target_window(time, desired)
        for which, values in signals.items():
            if scenario.system == 'cartpole':
                # the cart's velocity has no reference: its figures are taken about its peak
                start = float(values[0])
                peak = float(values[np.argmax(np.abs(values - start))])
                goal = target if which == 'position' else peak
                figures_of = response.response_figures(time, values, start, goal)
                if which == 'velocity':
                    figures_of['overshoot_pct'] = 0.0
                thesis_style[(joint, which)] = figures_of
            else:
                start = float(values[0]) if which == 'actual' else initial
                thesis_style[(joint, which)] = response.response_figures(
                    time[:end], values[:end], start, target, definition='thesis')
    return {'name': scenario.name, 'section': scenario.section, 'bag': bag,
            'figures': figures, 'segment': segment, 'study': scenario.study, 'steady': steady,
            'thesis_style': {f'{j}|{w}': v for (j, w), v in thesis_style.items()},
            'config': {'system': scenario.system, 'controller': scenario.controller,
                       'overrides': dict(scenario.overrides)}}


def reproduce(out: str, jobs: int = 2, duration: float = 10.0, progress=None) -> List[dict]:
    """Run every scenario (in ``jobs`` processes); write REPORT.md; return the summaries."""
    os.makedirs(os.path.join(out, 'bags'))
    scenarios = SCENARIOS + STUDY
    results = {}
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(run_scenario, s, out, duration): s for s in scenarios}
        for done, future in enumerate(as_completed(futures), start=1):
            result = future.result()
            results[result['name']] = result
            if progress:
                progress(done, len(scenarios), result['name'])
    ordered = [results[s.name] for s in scenarios]
    with open(os.path.join(out, 'REPORT.md'), 'w') as handle:
        handle.write(render_report(ordered, duration, out))
    _chattering_plot(ordered, os.path.join(out, 'figures', 'chattering_study.png'))
    return ordered


def render_report(results: List[dict], duration: float, out: str) -> str:
    """Render REPORT.md from the scenario summaries."""
    by_name = {r['name']: r for r in results}
    lines = ['# Reproduction of thesis chapter 5', '',
             f'Generated by `smc_control reproduce` ({duration:g} s per scenario, 1 kHz, RK4). '
             'Response figures: *standard* = delay at 50 %, rise 10-90 %; *thesis-style* = '
             'delay at 10 %, rise 0-90 % (analysis/response.py). For sine references the '
             'target level is the first peak of the desired signal.', '']
    for table, (name, published) in THESIS_TABLES.items():
        result = by_name[name]
        lines += [f'## Table {table}: {result["section"]}', '',
                  '| link | signal | figure | ours (standard) | ours (thesis-style) | '
                  'thesis |', '|---|---|---|---|---|---|']
        for (joint, which), values in published.items():
            ours = result['segment']['joints'][joint]['response'][which]
            styled = result['thesis_style'][f'{joint}|{which}']
            for figure, value in zip(ARM_FIGURES, values):
                if value is None:
                    continue
                lines.append(f'| {joint} | {which} | {figure} | {_fmt(ours[figure])} | '
                             f'{_fmt(styled[figure])} | {_fmt(value)} |')
        lines.append('')
    for table, (name, published) in CART_TABLES.items():
        result = by_name[name]
        lines += [f'## Table {table}: cart {" and ".join(published)} ({result["section"]})',
                  '', '| signal | figure | ours | thesis |', '|---|---|---|---|']
        for which, values in published.items():
            ours = result['thesis_style'][f'cart|{which}']
            for figure, value in zip(CART_FIGURES, values):
                lines.append(f'| cart {which} | {figure} | {_fmt(ours[figure])} | '
                             f'{_fmt(value)} |')
        lines.append('')
    lines += ['## Every scenario', '',
              '| scenario | section | joint | RMSE | max abs e | ITAE | settling [s] | '
              'u0 peak | u0 chattering [1/s] | u0 hf share |', '|---|---|---|---|---|---|---|'
              '---|---|---|']
    for result in results:
        if result['study']:
            continue
        segment = result['segment']
        effort = next(iter(segment['effort'].values()))
        for joint, data in segment['joints'].items():
            tracking = data['tracking']
            lines.append(
                f'| {result["name"]} | {result["section"]} | {joint} | '
                f'{_fmt(tracking["rmse"])} | {_fmt(tracking["max_abs_error"])} | '
                f'{_fmt(tracking["itae"])} | {_fmt(tracking["settling_time"])} | '
                f'{_fmt(effort["effort_peak"])} | {_fmt(effort["chattering"])} | '
                f'{_fmt(effort["hf_share"])} |')
    lines += ['', '## Comparisons the thesis draws', '']
    lines += _comparisons(by_name)
    lines += ['', '## Chattering study (arm, SMC on the Liu arm with friction and '
              'disturbance)', '',
              'Over the second half of each run (after the initial transient, which is the '
              'same for all). Whole-run high-frequency share of u0 (above 50 Hz).', '',
              '| switching | RMSE joint1 | RMSE joint2 | chattering u0 [1/s] | '
              'chattering u1 [1/s] | hf share u0 |', '|---|---|---|---|---|---|']
    for result in results:
        if not result['study']:
            continue
        steady, effort = result['steady'], result['segment']['effort']
        lines.append(f'| {result["name"].replace("chattering_", "")} | '
                     f'{_fmt(steady["rmse"][0])} | {_fmt(steady["rmse"][1])} | '
                     f'{_fmt(steady["chattering"][0])} | {_fmt(steady["chattering"][1])} | '
                     f'{_fmt(effort["u0"]["hf_share"])} |')
    lines += ['', '![chattering study](figures/chattering_study.png)', '',
              '## Figures', '']
    for result in results:
        if result['figures']:
            names = ', '.join(f'[{os.path.basename(f)}]({os.path.relpath(f, out)})'
                              for f in result['figures'])
            lines.append(f'- {result["name"]}: {names}')
    return '\n'.join(lines) + '\n'


def _comparisons(by_name) -> List[str]:
    smc, rbf = by_name['arm_smc']['segment'], by_name['arm_rbf_smc']['segment']
    lines = ['| quantity | SMC (5.1.1) | RBF-SMC (5.1.2) |', '|---|---|---|']
    for joint in ('joint1', 'joint2'):
        for label, key, group in (('overshoot %', 'overshoot_pct', 'response'),
                                  ('RMSE', 'rmse', 'tracking')):
            def value(segment):
                data = segment['joints'][joint][group]
                return data['actual'][key] if group == 'response' else data[key]
            lines.append(f'| {joint} {label} | {_fmt(value(smc))} | {_fmt(value(rbf))} |')
    for name in ('u0', 'u1'):
        lines.append(f'| {name} chattering [1/s] | {_fmt(smc["effort"][name]["chattering"])} | '
                     f'{_fmt(rbf["effort"][name]["chattering"])} |')
    plain = by_name['cartpole_smc_disturbed']['segment']
    compensated = by_name['cartpole_rbf_smc_disturbed']['segment']
    lines += ['', 'With and without RBF compensation (cart-pole, 1 N disturbance):', '',
              '| quantity | SMC | RBF-SMC |', '|---|---|---|']
    for joint in ('cart', 'pole'):
        lines.append(f'| {joint} RMSE | {_fmt(plain["joints"][joint]["tracking"]["rmse"])} | '
                     f'{_fmt(compensated["joints"][joint]["tracking"]["rmse"])} |')
    lines.append(f'| u chattering [1/s] | {_fmt(plain["effort"]["u0"]["chattering"])} | '
                 f'{_fmt(compensated["effort"]["u0"]["chattering"])} |')
    return lines


def _chattering_plot(results, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig, axes = plt.subplots(figsize=(6, 4))
    for result in results:
        if not result['study']:
            continue
        rmse, chattering = result['steady']['rmse'][0], result['steady']['chattering'][0]
        axes.loglog(chattering, rmse, 'o')
        axes.annotate(result['name'].replace('chattering_', ''), (chattering, rmse),
                      fontsize=8, xytext=(4, 4), textcoords='offset points')
    axes.set(xlabel='chattering index of u0, second half [N m / s]',
             ylabel='RMSE joint1, second half [rad]',
             title='Tracking error against chattering (arm SMC)')
    axes.grid(True, which='both', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main_progress(done, total, name):
    """Print one progress line per finished scenario."""
    print(f'[{done}/{total}] {name}', file=sys.stderr, flush=True)
