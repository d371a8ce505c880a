"""
Reproduce thesis chapter 5: every scenario, its tables and figures, beside the published values.

``smc_control reproduce [--out DIR] [--jobs N] [--duration S]`` runs each
scenario offline (thesis parameters where the thesis states them, the
documented defaults of ``systems`` and the controllers where it does not),
writes a bag and the figures per scenario, a chattering study on the arm, and
``REPORT.md``: each thesis table with our values (standard and thesis-style
response definitions, ``analysis.response``) beside the published ones, then
the full metric set and the comparisons the thesis draws.  Besides the
thesis's own scenarios it runs Liu's examples chap6_1 and chap9_7, which 5.2.1
and 5.1.2 follow, as Liu sets them up (``Scenario.source`` says where from).
"""

from concurrent.futures import as_completed, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
import gc
import math
import multiprocessing
import os
import signal
import sys
import time
from typing import Dict, List

import numpy as np

from ..analysis.report import format_value as _fmt
from ..analysis.units import EFFORT_UNITS, joint_unit, labelled

ARM_TORQUE = EFFORT_UNITS['arm']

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
#: initial state [q1, q2, dq1, dq2] of the arm-table variant with link 2 on its reference
ON_REFERENCE = (0.0, 1.0, 0.0, 0.0)
#: Tables 5.6 and 5.7: "position" and "velocity" of 5.2, read as the pendulum angle x1
#: and rate x2 (Figures 5.17, 5.18, 5.21, 5.23 carry Liu chap6_1's plot labels)
PENDULUM_TABLES = {
    '5.6': ('pendulum_smc', {'x1': (1.37, 1.71, 2.0, 5.8, 1.1),
                             'x2': (0.5, 0.63, 0.85, 4.18, 5.41)}),
    '5.7': ('pendulum_rbf_smc', {'x1': (1.37, 1.73, 2.09, 5.46, 1.1),
                                 'x2': (0.49, 0.65, 0.88, 4.35, 5.20)}),
}
#: the same published values set against the full cart-pole's cart (an extra)
CART_TABLES = {table: (name.replace('pendulum', 'cartpole'),
                       dict(zip(('position', 'velocity'), published.values())))
               for table, (name, published) in PENDULUM_TABLES.items()}
CART_FIGURES = ('delay_time', 'rise_time', 'peak_time', 'settling_time', 'overshoot_pct')
#: seconds left out as the initial transient where a figure says "after the transient"
TRANSIENT = 1.0
#: the RK4 step of the continuous loop [s] (Liu's examples run ode45 with the law inside)
CONTINUOUS_STEP = 1e-4
#: Liu's Gaussian exp(-||z - c||^2 / b^2) with b = 10 is width b / sqrt(2) here
LIU_WIDTH = 10.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Scenario:
    """One run of the reproduction."""

    name: str
    system: str
    controller: str
    section: str
    overrides: Dict[str, object] = field(default_factory=dict)
    study: bool = False
    #: where the scenario's settings come from, when not the thesis
    source: str = ''
    #: whether the report also gives the continuous loop's figures (the law evaluated at
    #: every RK4 stage of CONTINUOUS_STEP), the limit of the sampled loop
    continuous: bool = False


#: Liu's example that thesis 5.2.1 follows, run as Liu sets it up
LIU_CHAP6_1 = Scenario(
    'liu_chap6_1', 'pendulum', 'smc', 'Liu chap6_1: backstepping SMC of the pendulum, '
    'disturbance 10 sin t', {
        'initial_state': (math.pi / 60.0, 0.0), 'smc.c1': 35.0, 'smc.c2': 35.0,
        'smc.eta': 10.1, 'smc.gain_offset': 0.001, 'smc.switching': 'sign',
        'plant.disturbance': True, 'plant.disturbance_amplitude': 10.0,
        'plant.disturbance_omega': 1.0},
    source='J. Liu, MATLAB example chap6_1 (controller chap6_1ctrl.m): c1 = c2 = 35, '
    'xite = D + 0.1 with D = 10, ut divided by gx + 0.001; x0 = [pi/60, 0], '
    'x1d = 0.1 sin(pi t); on the plant the disturbance 10 sin t that D bounds (assumed: '
    "Liu's plant file for chap6_1 was not found, only its controller)", continuous=True)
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
) + tuple(
    Scenario(f'arm_{controller}_on_reference', 'arm', controller, f'{section}, from '
             f'[q1, q2, dq1, dq2] = {list(ON_REFERENCE)}', {'initial_state': ON_REFERENCE})
    for controller, section in (('smc', '5.1.1 SMC'), ('rbf_smc', '5.1.2 RBF-SMC'),
                                ('computed_torque', '5.1.3 feedback linearization'))
) + (
    LIU_CHAP6_1,
    replace(LIU_CHAP6_1, name='liu_chap6_1_implicit', continuous=False,
            section='Liu chap6_1 with the implicit switching law (Acary and Brogliato 2010) in '
            'place of sign, same gains',
            overrides=dict(LIU_CHAP6_1.overrides, **{'smc.switching': 'implicit'}),
            source=LIU_CHAP6_1.source + '; switching: implicit instead of sign'),
    replace(LIU_CHAP6_1, name='liu_chap6_1_implicit_tde', continuous=False,
            section='Liu chap6_1 with the implicit switching law and a time-delay estimate of '
            'the disturbance in place of sign, same gains',
            overrides=dict(LIU_CHAP6_1.overrides, **{'smc.switching': 'implicit_tde'}),
            source=LIU_CHAP6_1.source + '; switching: implicit_tde instead of sign'),
    Scenario('liu_chap9_7', 'arm', 'rbf_smc', 'Liu chap9_7: RBF adaptive SMC of the arm, '
             'one network per joint', {
                 'plant.model': 'p_vector', 'plant.friction': True,
                 'plant.friction_coeff': 0.2, 'plant.disturbance': True,
                 'plant.disturbance_amplitude': 0.1, 'initial_state': (0.09, -0.09, 0.0, 0.0),
                 'reference.amplitude': (0.1, 0.1), 'reference.omega': (1.0, 1.0),
                 'reference.phase': (0.0, 0.0), 'rbf_smc.lambda': (5.0, 5.0),
                 'rbf_smc.kv': (20.0, 20.0), 'rbf_smc.gamma': 15.0, 'rbf_smc.eps_n': 0.2,
                 'rbf_smc.b_d': 0.1, 'rbf_smc.network': 'per_joint',
                 'rbf_smc.centres': 'diagonal', 'rbf_smc.centre_range': 0.15,
                 'rbf_smc.input_scaling': 'none', 'rbf_smc.n_nodes': 7,
                 'rbf_smc.width': LIU_WIDTH, 'rbf_smc.initial_weight': 0.1,
                 'rbf_smc.switching': 'sign'},
             source='J. Liu, MATLAB example chap9_7 '
             '(chap9_7ctrl.m, chap9_7plant.m): p = [2.9, 0.76, 0.87, 3.04, 0.87], x0 = '
             '[0.09, 0, -0.09, 0], qd = 0.1 sin t, Fai = 5I, Kv = 20I, adaptation 15 h r, '
             'epN = 0.2, bd = 0.1, F = 0.2 sgn(dq), told = 0.1 sin t, 7 nodes per joint at '
             '0.1 [-1.5 .. 1.5], b = 10, weights 0.1'),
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
        ('super_twisting', {'smc.switching': 'super_twisting'}),
        ('implicit', {'smc.switching': 'implicit'}),
        ('implicit_tde', {'smc.switching': 'implicit_tde'})))


def run_scenario(scenario: Scenario, out: str, duration: float) -> dict:
    """Simulate, record, analyze and plot one scenario; return its summary."""
    from ..analysis import report
    from ..analysis.plots import plot_run
    from ..bag.reader import run_of
    from ..bag.writer import write_result
    from ..config import build
    from ..loop.single import simulate
    start = time.monotonic()
    config = build(scenario.system, scenario.controller, overrides=dict(scenario.overrides))
    result = simulate(config, duration=duration)
    bag = os.path.join(out, 'bags', scenario.name)
    write_result(result, bag)
    run = run_of(result, bag)  # what the bag reads as, without reading it
    analyzed = report.analyze(run)
    figures = [] if scenario.study else plot_run(run, os.path.join(out, 'figures',
                                                                   scenario.name))
    segment = analyzed['segments'][0]
    after = run.time >= min(TRANSIENT, duration / 2)
    steady = _steady(run, duration)
    if scenario.continuous:
        substeps = max(1, round(config.dt / CONTINUOUS_STEP))
        loop = build(scenario.system, scenario.controller,
                     overrides=dict(scenario.overrides, substeps=substeps))
        steady['continuous'] = _steady(run_of(simulate(loop, duration, continuous=True)),
                                       duration)
        steady['continuous']['step'] = loop.dt / substeps
    figures_of = _cart_figures(run) if scenario.system == 'cartpole' else _responses(run)
    sinusoids = _sinusoids(run, config.reference, after)
    return {'name': scenario.name, 'section': scenario.section, 'bag': bag,
            'figures': figures, 'segment': segment, 'study': scenario.study, 'steady': steady,
            'responses': figures_of, 'sinusoids': sinusoids, 'source': scenario.source,
            'config': {'system': scenario.system, 'controller': scenario.controller,
                       'overrides': dict(scenario.overrides)},
            'dt': config.dt, 'seconds': time.monotonic() - start}


def _steady(run, duration: float) -> dict:
    """
    Return a run's steady figures, keyed as ``run_scenario`` reports them.

    RMSE and chattering over the second half, max |e| after the transient,
    the effort's range over the whole run.
    """
    from ..analysis import metrics
    half = run.time >= duration / 2
    after = run.time >= min(TRANSIENT, duration / 2)
    joints, inputs = range(len(run.joint_names)), range(run.effort.shape[1])
    return {'rmse': [metrics.rmse(run.error[half, j], run.time[half]) for j in joints],
            'chattering': [metrics.total_variation_rate(run.effort[half, i], run.time[half])
                           for i in inputs],
            'max_error_after_transient': [float(np.max(np.abs(run.error[after, j])))
                                          for j in joints],
            'effort_min': [float(np.min(run.effort[:, i])) for i in inputs],
            'effort_max': [float(np.max(run.effort[:, i])) for i in inputs]}


def _responses(run) -> dict:
    """
    Return the response figures of every joint's position and velocity.

    Keys: 'joint|position or velocity|actual or desired|standard or thesis'
    (the definitions of ``analysis.response``).

    The settling time of an actual signal is that of its tracking error: the time
    after which |desired - actual| stays within 2 % of the largest |desired|.
    """
    from ..analysis import metrics, response
    out = {}
    for j, joint in enumerate(run.joint_names):
        for quantity, actual, desired in (
                ('position', run.position[:, j], run.ref_position[:, j]),
                ('velocity', run.velocity[:, j], run.ref_velocity[:, j])):
            initial, target, end = response.target_window(run.time, desired)
            band = max(1e-6, 0.02 * float(np.max(np.abs(desired))))
            settling = metrics.settling_time(desired - actual, run.time, band)
            for which, values, start in (('actual', actual, float(actual[0])),
                                         ('desired', desired, initial)):
                for definition in ('standard', 'thesis'):
                    figures = response.response_figures(
                        run.time[:end], values[:end], start, target, definition=definition,
                        reference_initial=initial if which == 'actual' else None)
                    # the actual signal's settling is its tracking error's, not its own
                    figures['settling_time'] = settling if which == 'actual' else math.nan
                    figures['undefined'].pop('settling_time', None)
                    if which == 'actual' and math.isnan(settling):
                        figures['undefined']['settling_time'] = (
                            'the tracking error does not stay within 2 % of the largest '
                            '|desired| by the end of the run')
                    out['|'.join((joint, quantity, which, definition))] = figures
    return out


def _sinusoids(run, reference: dict, after: np.ndarray) -> dict:
    """
    Return the sinusoid figures of each joint's position and velocity after the transient.

    Keys 'joint|position or velocity'; none for a joint whose reference is
    not a moving sine.
    """
    from ..analysis import response
    out = {}
    if reference['kind'] != 'sine':
        return out
    for j, joint in enumerate(run.joint_names):
        omega = float(reference['omega'][j])
        if omega <= 0 or reference['amplitude'][j] == 0:
            continue
        for quantity, actual, desired in (
                ('position', run.position[:, j], run.ref_position[:, j]),
                ('velocity', run.velocity[:, j], run.ref_velocity[:, j])):
            out[f'{joint}|{quantity}'] = response.sinusoid_figures(
                run.time[after], actual[after], desired[after], omega)
    return out


def _cart_figures(run) -> dict:
    """Return the cart's position and velocity figures, keyed 'cart|position' and so on."""
    from ..analysis import response
    j = run.joint_names.index('cart')
    time, desired = run.time, run.ref_position[:, j]
    _, target, _ = response.target_window(time, desired)
    out = {}
    for which, values in (('position', run.position[:, j]), ('velocity', run.velocity[:, j])):
        # the cart's velocity has no reference: its figures are taken about its peak
        start = float(values[0])
        peak = float(values[np.argmax(np.abs(values - start))])
        figures = response.response_figures(time, values, start,
                                            target if which == 'position' else peak)
        if which == 'velocity':
            figures['overshoot_pct'] = 0.0
        out[f'cart|{which}'] = figures
    return out


def reproduce(out: str, jobs: int = 2, duration: float = 10.0, progress=None) -> List[dict]:
    """Run every scenario (in ``jobs`` processes); write REPORT.md; return the summaries."""
    os.makedirs(os.path.join(out, 'bags'))
    scenarios = SCENARIOS + STUDY
    results = {}
    # the workers are forked: the parent's objects are frozen out of their garbage collection
    # (as Python's gc docs advise; a worker forked from a test process that had run rclpy
    # nodes segfaulted collecting what it inherited)
    gc.collect()
    gc.freeze()
    context = _TrackedContext()
    pool = ProcessPoolExecutor(max_workers=max(1, jobs), mp_context=context,
                               initializer=_ignore_interrupts)
    try:
        futures = {pool.submit(run_scenario, s, out, duration): s for s in scenarios}
        for done, future in enumerate(as_completed(futures), start=1):
            result = future.result()
            results[result['name']] = result
            if progress:
                progress(done, len(scenarios), result['name'], result['seconds'])
    except BaseException:  # an error, SIGINT or SIGTERM: no worker outlives the command
        _stop_workers(pool, context.processes)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        gc.unfreeze()
    ordered = [results[s.name] for s in scenarios]
    with open(os.path.join(out, 'REPORT.md'), 'w') as handle:
        handle.write(render_report(ordered, duration, out))
    _chattering_plot(ordered, os.path.join(out, 'figures', 'chattering_study.png'))
    return ordered


def _ignore_interrupts() -> None:
    """
    Leave SIGINT to the parent, which stops the workers (one message, not one a worker).

    SIGTERM, with which the parent stops them, ends a worker at once: a forked
    worker would otherwise inherit the command's handler and print its unwinding.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class _TrackedContext:
    """A fork context that keeps the processes it starts, so that a stop can end them."""

    def __init__(self):
        """Fork, as the platform's default: the workers share the parent's imports."""
        self.base = multiprocessing.get_context('fork')
        self.processes = []

    def Process(self, *args, **kwargs):  # noqa: N802 (the name the executor calls)
        """Return a process of the fork context, kept."""
        process = self.base.Process(*args, **kwargs)
        self.processes.append(process)
        return process

    def __getattr__(self, name):
        """Give everything else of the fork context (queues, locks, the start method)."""
        return getattr(self.base, name)


def _stop_workers(pool: ProcessPoolExecutor, workers) -> None:
    """Terminate the pool's worker processes and wait for them."""
    pool.shutdown(wait=False, cancel_futures=True)
    for worker in workers:
        if worker.is_alive():
            worker.terminate()
    for worker in workers:
        worker.join(timeout=10)


def render_report(results: List[dict], duration: float, out: str) -> str:
    """Render REPORT.md from the scenario summaries."""
    by_name = {r['name']: r for r in results}
    lines = ['# Reproduction of thesis chapter 5', '',
             f'Generated by `smc_control reproduce` ({duration:g} s per scenario, 1 kHz, RK4). '
             'Response figures: *standard* = delay at 50 %, rise 10-90 %; *thesis-style* = '
             'delay at 10 %, rise 0-90 % (analysis/response.py). For sine references the '
             'target level is the first peak of the desired signal.', '']
    for table, (name, published) in THESIS_TABLES.items():
        result, variant = by_name[name], by_name[f'{name}_on_reference']
        lines += [f'## Table {table}: {result["section"]}', '',
                  "Ours from rest at q = 0, as the thesis's scenario; beside it, from "
                  f'[q1, q2, dq1, dq2] = {list(ON_REFERENCE)} (link 2 on its reference).', '',
                  '| link | signal | figure | ours (standard) | ours (thesis-style) | '
                  'thesis | on reference (standard) | on reference (thesis-style) |',
                  '|---|---|---|---|---|---|---|---|']
        notes = _Notes()
        for (joint, which), values in published.items():
            for figure, value in zip(ARM_FIGURES, values):
                if value is None:
                    continue
                cells = [notes.cell(r['responses'][f'{joint}|position|{which}|{style}'],
                                    figure)
                         for r in (result, variant) for style in ('standard', 'thesis')]
                lines.append(f'| {joint} | {which} | {figure} | {cells[0]} | {cells[1]} | '
                             f'{_fmt(value)} | {cells[2]} | {cells[3]} |')
        lines += notes.lines() + ['']
        lines += _sinusoid_table((result, variant), ('ours', 'on reference'))
    for table, (name, published) in PENDULUM_TABLES.items():
        result = by_name[name]
        lines += [f'## Table {table}: pendulum angle x1 and rate x2 ({result["section"]})', '',
                  'The "position" and "velocity" of the thesis read as x1 and x2 (see '
                  'docs/REPRODUCTION.md); the thesis gives one row per signal. Settling time: '
                  'of the tracking error, into 2 % of the largest |desired|.', '',
                  '| signal | figure | ours (standard) | ours (thesis-style) | thesis |',
                  '|---|---|---|---|---|']
        notes = _Notes()
        for row, values in published.items():
            quantity = 'position' if row == 'x1' else 'velocity'
            for which in ('actual', 'desired'):
                for figure, value in zip(CART_FIGURES, values):
                    if which == 'desired' and figure == 'settling_time':
                        continue
                    cells = [notes.cell(result['responses'][f'pole|{quantity}|{which}|{style}'],
                                        figure)
                             for style in ('standard', 'thesis')]
                    thesis = _fmt(value) if which == 'actual' else ''
                    lines.append(f'| {row} {which} | {figure} | {cells[0]} | {cells[1]} | '
                                 f'{thesis} |')
        lines += notes.lines() + ['']
        lines += _sinusoid_table((result,), ('ours',))
    for table, (name, published) in CART_TABLES.items():
        result = by_name[name]
        lines += [f'### Extra to Table {table}: the cart of the full cart-pole '
                  f'({result["section"]})', '',
                  'Not a reproduction: the same published values set against the cart of '
                  'the full cart-pole moving to a 0.5 m step, a reading of the tables this '
                  'package used to give.', '', '| signal | figure | ours | thesis |',
                  '|---|---|---|---|']
        notes = _Notes()
        for which, values in published.items():
            ours = result['responses'][f'cart|{which}']
            for figure, value in zip(CART_FIGURES, values):
                lines.append(f'| cart {which} | {figure} | {notes.cell(ours, figure)} | '
                             f'{_fmt(value)} |')
        lines += notes.lines() + ['']
    lines += _liu_sections(by_name)
    lines += ['## Every scenario', '',
              'u is the unit of the joint (rad; m for the cart); efforts are in N m on the '
              'arm and in N on the pendulum and the cart-pole.', '',
              '| scenario | section | joint | RMSE [u] | max abs e [u] | ITAE [u s^2] | '
              'settling [s] | u0 peak | u0 chattering [u0/s] | u0 hf share |',
              '|---|---|---|---|---|---|---|---|---|---|']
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
              f'| switching | RMSE joint1 [{joint_unit("joint1")}] | RMSE joint2 '
              f'[{joint_unit("joint2")}] | chattering u0 [{ARM_TORQUE}/s] | chattering u1 '
              f'[{ARM_TORQUE}/s] | hf share u0 |', '|---|---|---|---|---|---|']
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


class _Notes:
    """The footnotes of one table: each undefined figure's reason, numbered once."""

    def __init__(self):
        """Start with no footnote."""
        self.reasons = []

    def cell(self, figures: dict, figure: str) -> str:
        """Return the cell of ``figure``: its value, or a dash and the number of its reason."""
        reason = figures.get('undefined', {}).get(figure)
        if reason is None:
            trough = figure == 'peak_time' and figures.get('extremum') == 'trough'
            return _fmt(figures[figure]) + (' (trough)' if trough else '')
        if reason not in self.reasons:
            self.reasons.append(reason)
        return f'- ({self.reasons.index(reason) + 1})'

    def lines(self) -> List[str]:
        """Return the footnotes, under the table."""
        return [''] + [f'- ({n}) {reason}' for n, reason in enumerate(self.reasons, 1)] \
            if self.reasons else []


def _sinusoid_table(results, labels) -> List[str]:
    """Render the sinusoid figures of ``results`` (one column group each) as one table."""
    keys = list(results[0]['sinusoids'])
    if not keys:
        return []
    head = ''.join(f' {label}: amplitude ratio | {label}: phase lag [deg] | '
                   f'{label}: RMS error [u] |' for label in labels)
    lines = [f'Sinusoid figures after the first {TRANSIENT:g} s: each signal fitted with a '
             "sinusoid at its reference's frequency; a positive lag is the actual signal "
             'behind the desired (analysis/response.py).', '',
             f'| joint | signal |{head}', '|---|---|' + '---|' * (3 * len(labels))]
    for key in keys:
        joint, quantity = key.split('|')
        cells = ''.join(f' {_fmt(f["amplitude_ratio"])} | {_fmt(f["phase_lag_deg"])} | '
                        f'{_fmt(f["rmse"])} |'
                        for f in (result['sinusoids'][key] for result in results))
        lines.append(f'| {joint} | {quantity} |{cells}')
    return lines + ['']


def _liu_sections(by_name) -> List[str]:
    """Render the scenarios of Liu's examples: source, settings, tracking and control range."""
    lines = ["## Liu's examples", '',
             'The published examples the thesis follows, run as Liu sets them up (settings '
             'checked against his MATLAB files; see docs/REPRODUCTION.md). Max |e| is taken '
             f'after the first {TRANSIENT:g} s.', '']
    for scenario in SCENARIOS:
        if not scenario.source:
            continue
        result = by_name[scenario.name]
        steady, segment = result['steady'], result['segment']
        settings = ', '.join(f'`{key} = {_setting(value)}`'
                             for key, value in scenario.overrides.items())
        lines += [f'### {scenario.name}: {scenario.section}', '',
                  f'Source: {scenario.source}.', '',
                  f'Settings over the `{scenario.system}` defaults, controller '
                  f'`{scenario.controller}`: {settings}.', '',
                  '| joint | RMSE | max abs e | max abs e after transient | settling [s] |',
                  '|---|---|---|---|---|']
        for j, (joint, data) in enumerate(segment['joints'].items()):
            tracking = data['tracking']
            lines.append(f'| {joint} | {_fmt(tracking["rmse"])} | '
                         f'{_fmt(tracking["max_abs_error"])} | '
                         f'{_fmt(steady["max_error_after_transient"][j])} | '
                         f'{_fmt(tracking["settling_time"])} |')
        lines += ['', '| input | min | max | chattering [input/s] |', '|---|---|---|---|']
        for i, (name, effort) in enumerate(segment['effort'].items()):
            lines.append(f'| {name} | {_fmt(steady["effort_min"][i])} | '
                         f'{_fmt(steady["effort_max"][i])} | {_fmt(effort["chattering"])} |')
        lines.append('')
        if 'continuous' in steady:
            lines += _continuous_table(result)
    return lines


def _continuous_table(result: dict) -> List[str]:
    """Render the sampled loop's steady figures beside the continuous loop's."""
    steady, continuous = result['steady'], result['steady']['continuous']
    joints = list(result['segment']['joints'])
    inputs = list(result['segment']['effort'])
    rate = 1.0 / result['dt']
    lines = [f'The same law run continuously, evaluated at every RK4 stage of '
             f'{continuous["step"] * 1e3:g} ms (the limit the sampled loop tends to as its '
             'period shrinks; Liu runs his examples so, with the law inside ode45), beside the '
             f'sampled loop of the bag (the law held over each {1e3 / rate:g} ms period). '
             f'RMSE and chattering over the second half of the run, max |e| after '
             f'{TRANSIENT:g} s:', '',
             '| loop | ' + ' | '.join(f'{j} max abs e after transient | {j} RMSE'
                                      for j in joints) + ' | ' + ' | '.join(
                 f'{i} chattering [input/s]' for i in inputs) + ' |',
             '|---|' + '---|---|' * len(joints) + '---|' * len(inputs)]
    for label, figures in ((f'sampled, {rate:g} Hz', steady),
                           (f'continuous, {continuous["step"] * 1e3:g} ms RK4', continuous)):
        cells = [f'{_fmt(figures["max_error_after_transient"][j])} | {_fmt(figures["rmse"][j])}'
                 for j in range(len(joints))]
        cells += [_fmt(figures['chattering'][i]) for i in range(len(inputs))]
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return lines + ['']


def _setting(value) -> str:
    if isinstance(value, (tuple, list)):
        return '[' + ', '.join(_setting(v) for v in value) + ']'
    return _fmt(float(value)) if isinstance(value, float) else str(value)


def _comparisons(by_name) -> List[str]:
    """
    Render SMC against RBF-SMC on one plant, beside the thesis's reading of them.

    The thesis sets SMC on the point-mass arm (5.1.1) against RBF-SMC on
    Liu's arm with friction and disturbance (5.1.2); here both run on the
    latter, from the same start on the same reference (the SMC run is the
    chattering study's sign run), and each overshoot is set against the
    thesis's ordering of its Tables 5.2 and 5.4.
    """
    smc, rbf = by_name['chattering_sign']['segment'], by_name['arm_rbf_smc']['segment']
    lines = ["SMC against RBF-SMC on one plant: Liu's arm with friction and disturbance "
             '(3.81-3.85), the same start and reference (the SMC run is the chattering '
             "study's sign run; the thesis sets SMC on the point-mass arm instead).", '',
             '| quantity | SMC | RBF-SMC | thesis SMC (5.2) | thesis RBF-SMC (5.4) | '
             'ordered as in the thesis? |', '|---|---|---|---|---|---|']
    for joint in ('joint1', 'joint2'):
        ours = [segment['joints'][joint]['response']['actual']['overshoot_pct']
                for segment in (smc, rbf)]
        thesis = [THESIS_TABLES[table][1][(joint, 'actual')][3] for table in ('5.2', '5.4')]
        lines.append(f'| {joint} overshoot % | {_fmt(ours[0])} | {_fmt(ours[1])} | '
                     f'{_fmt(thesis[0])} | {_fmt(thesis[1])} | {_ordering(ours, thesis)} |')
        lines.append(f'| {joint} RMSE [{joint_unit(joint)}] | '
                     f'{_fmt(smc["joints"][joint]["tracking"]["rmse"])} | '
                     f'{_fmt(rbf["joints"][joint]["tracking"]["rmse"])} | | | |')
    for name in ('u0', 'u1'):
        lines.append(f'| {labelled(f"{name} chattering", "arm")} | '
                     f'{_fmt(smc["effort"][name]["chattering"])} | '
                     f'{_fmt(rbf["effort"][name]["chattering"])} | | | |')
    plain = by_name['cartpole_smc_disturbed']['segment']
    compensated = by_name['cartpole_rbf_smc_disturbed']['segment']
    lines += ['', 'With and without RBF compensation (cart-pole, 1 N disturbance):', '',
              '| quantity | SMC | RBF-SMC |', '|---|---|---|']
    for joint in ('cart', 'pole'):
        lines.append(f'| {joint} RMSE | {_fmt(plain["joints"][joint]["tracking"]["rmse"])} | '
                     f'{_fmt(compensated["joints"][joint]["tracking"]["rmse"])} |')
    lines.append(f'| u chattering [{EFFORT_UNITS["cartpole"]}/s] | '
                 f'{_fmt(plain["effort"]["u0"]["chattering"])} | '
                 f'{_fmt(compensated["effort"]["u0"]["chattering"])} |')
    return lines


def _ordering(ours, thesis) -> str:
    """Say whether RBF-SMC's figure is below SMC's here as in the thesis, or the opposite."""
    if any(value is None or not math.isfinite(value) for value in ours):
        return 'not comparable: a figure does not hold here (see the tables above)'
    if (ours[1] < ours[0]) == (thesis[1] < thesis[0]):
        return 'yes: RBF-SMC ' + ('lower' if ours[1] < ours[0] else 'not lower')
    return (f'no, the opposite: RBF-SMC {"lower" if ours[1] < ours[0] else "higher"} here, '
            f'{"lower" if thesis[1] < thesis[0] else "higher"} in the thesis')


def _chattering_plot(results, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig, axes = plt.subplots(figsize=(6, 4))
    markers = iter('osD^vP*X')
    for result in results:
        if not result['study']:
            continue
        rmse, chattering = result['steady']['rmse'][0], result['steady']['chattering'][0]
        # a legend, not labels at the points: nearby points' labels overlapped
        axes.loglog(chattering, rmse, next(markers, 'o'), linestyle='none',
                    label=result['name'].replace('chattering_', ''))
    axes.legend(fontsize=8, title='switching', title_fontsize=8)
    axes.set(xlabel=f'chattering index of u0, second half [{ARM_TORQUE} / s]',
             ylabel=f'RMSE joint1, second half [{joint_unit("joint1")}]',
             title='Tracking error against chattering (arm SMC)')
    axes.grid(True, which='both', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


class ScenarioProgress:
    """Print one line per finished scenario, with the rate and the time left."""

    def __init__(self):
        """Start the clock."""
        from ..progress import Progress
        self.clock = Progress('reproduce', unit='scenarios')

    def __call__(self, done, total, name, seconds):
        """Report scenario ``name``, the ``done``-th of ``total``, which took ``seconds``."""
        self.clock.total = total
        print(f'[{done}/{total}] {name} ({seconds:.1f} s): {self.clock.line(done / total)}',
              file=sys.stderr, flush=True)
