"""
Figures of a recorded run: the counterparts of the thesis's Figures 5.1 to 5.23.

Written as PNG with matplotlib's non-interactive Agg backend.  Every figure
marks controller switches with dashed vertical lines.
"""

import os
from typing import Dict, List

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

from matplotlib.ticker import FuncFormatter  # noqa: E402
import numpy as np  # noqa: E402

from .units import effort_unit, input_names, joint_unit  # noqa: E402
from ..bag.reader import RunData  # noqa: E402

#: plain tick labels (0.01, -100) where symlog's default prints 8.96536x10^-1
PLAIN_TICKS = FuncFormatter(lambda value, _: f'{value:g}')


def _mark_switches(axes, run: RunData):
    for t, name in run.switches[1:]:
        axes.axvline(t, color='grey', linestyle='--', linewidth=0.8)
        axes.annotate(name, (t, 1.0), xycoords=('data', 'axes fraction'), fontsize=7,
                      rotation=90, va='top', ha='right', color='grey')


#: figure margins (fractions of the figure): fixed, since tight_layout's measuring of every
#: label cost as much as drawing the figure
MARGINS = {'left': 0.11, 'right': 0.98, 'bottom': 0.15, 'top': 0.9, 'hspace': 0.25}


def _save(fig, directory, name) -> str:
    path = os.path.join(directory, name)
    fig.subplots_adjust(**MARGINS)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_run(run: RunData, directory: str) -> List[str]:
    """Write every figure of ``run`` into ``directory``; return the paths."""
    os.makedirs(directory, exist_ok=True)
    written = []
    for j, joint in enumerate(run.joint_names):
        unit = joint_unit(joint, run.descriptor)
        fig, axes = plt.subplots(figsize=(7, 3.2))
        axes.plot(run.time, run.ref_position[:, j], label='desired', linewidth=1.5)
        axes.plot(run.time, run.position[:, j], '--', label='actual', linewidth=1.2)
        axes.set(xlabel='time [s]', ylabel=f'{joint} position [{unit}]',
                 title=f'Desired and actual {joint}')
        axes.legend()
        _mark_switches(axes, run)
        written.append(_save(fig, directory, f'position_{joint}.png'))

        vel_unit = f'{unit}/s'
        fig, axes = plt.subplots(figsize=(7, 3.2))
        axes.plot(run.time, run.ref_velocity[:, j], label='desired')
        axes.plot(run.time, run.velocity[:, j], '--', label='actual')
        axes.set(xlabel='time [s]', ylabel=f'{joint} velocity [{vel_unit}]',
                 title=f'Velocity tracking of {joint}')
        axes.legend()
        _mark_switches(axes, run)
        written.append(_save(fig, directory, f'velocity_{joint}.png'))

    fig, axes = plt.subplots(figsize=(7, 3.2))
    for j, joint in enumerate(run.joint_names):  # log: the error after the transient shows
        axes.plot(run.time, np.abs(run.error[:, j]),
                  label=f'{joint} [{joint_unit(joint, run.descriptor)}]')
    axes.set(xlabel='time [s]', ylabel='|e| = |desired - actual|', yscale='log',
             title='Tracking error (log scale)')
    axes.legend()
    _mark_switches(axes, run)
    written.append(_save(fig, directory, 'tracking_error.png'))

    unit = effort_unit(run.descriptor)
    for i, name in enumerate(input_names(run)):
        fig, axes = plt.subplots(figsize=(7, 3.2))
        axes.plot(run.time, run.effort[:, i], linewidth=0.8)
        axes.set(xlabel='time [s]', ylabel=f'{name} [{unit}]', title=f'Control input: {name}')
        _mark_switches(axes, run)
        written.append(_save(fig, directory, f'effort_u{i}.png'))

    written += _internals(run, directory)
    return written


def _internals(run: RunData, directory: str) -> List[str]:
    written = []
    for controller, series in run.states.items():
        sliding = [k for k, label in enumerate(series.labels) if label.startswith('s')]
        if sliding:
            fig, axes = plt.subplots(figsize=(7, 3.2))
            for k in sliding:
                axes.plot(series.time, series.values[:, k], label=series.labels[k],
                          linewidth=0.8)
            units = {joint_unit(joint, run.descriptor) for joint in run.joint_names}
            unit = f'{units.pop()}/s' if len(units) == 1 else 'joint units/s'
            axes.set(xlabel='time [s]', ylabel=f'sliding variable s [{unit}]', yscale='symlog',
                     title=f'Sliding variable of {controller}')
            axes.yaxis.set_major_formatter(PLAIN_TICKS)
            axes.legend()
            _mark_switches(axes, run)
            written.append(_save(fig, directory, f'sliding_{controller}.png'))
        estimates = _estimates(run, controller, series)
        if estimates:
            fig, axes = plt.subplots(figsize=(7, 3.2))
            for label, (t, values) in estimates.items():
                axes.plot(t, values, label=label, linewidth=1.0)
            axes.set(xlabel='time [s]', ylabel=_estimate_label(run, estimates),
                     title=f'Function approximation by {controller}')
            axes.legend()
            _mark_switches(axes, run)
            written.append(_save(fig, directory, f'approximation_{controller}.png'))
    return written


def _estimates(run: RunData, controller: str, series) -> Dict[str, tuple]:
    """Return {label: (t, values)} of ||f||, ||f_hat|| (arm) or f, f_hat, g, g_hat (pendulum)."""
    labels = series.labels
    out = {}
    if 'f_hat1' in labels:
        from .report import f_hat_columns
        f_hat = series.values[:, f_hat_columns(labels)]
        out['||f_hat||'] = (series.time, np.linalg.norm(f_hat, axis=1))
        truth = _true_function(run, controller)
        if truth is not None:
            out['||f||'] = (run.time, np.linalg.norm(truth['f'], axis=1))
    elif 'g_hat' in labels:
        out['f_hat'] = (series.time, series.column('f_hat'))
        out['g_hat'] = (series.time, series.column('g_hat'))
        truth = _true_function(run, controller)
        if truth is not None:
            out['f'] = (run.time, truth['f'])
            out['g'] = (run.time, truth['g'])
    return out


def _estimate_label(run: RunData, estimates) -> str:
    """Return the y label of an approximation plot, with the units of what it shows."""
    if '||f_hat||' in estimates:  # the arm's f is a torque (thesis 3.60)
        return f'||f||, ||f_hat|| [{effort_unit(run.descriptor)}]'
    # the pendulum's f is an acceleration, g an acceleration per unit force (thesis 4.2)
    return 'f [rad/s^2], g [rad/(N s^2)]'


def _true_function(run: RunData, controller: str):
    from .report import true_functions
    return true_functions(run, controller, np.ones(len(run.time), dtype=bool))


def plot_compare(runs: List[RunData], names: List[str], directory: str) -> List[str]:
    """
    Overlay the runs' positions, errors and efforts; one figure per joint or input.

    Runs of different systems (other joints) are overlaid with the runs of their
    own system only, in figures named after it (``compare_pendulum_pole.png``).
    """
    os.makedirs(directory, exist_ok=True)
    groups = {}
    for run, name in zip(runs, names):
        key = (tuple(run.joint_names), len(input_names(run)))
        groups.setdefault(key, []).append((run, name))
    written, used = [], set()
    for k, members in enumerate(groups.values()):
        prefix = 'compare_'
        if len(groups) > 1:  # two URDF arms are both 'urdf': the second gets its number
            system = getattr(members[0][0].descriptor, 'name', None) or 'system'
            label = system if system not in used else f'{system}{k}'
            used.add(label)
            prefix += f'{label}_'
        written += _compare_group([run for run, _ in members], [name for _, name in members],
                                  directory, prefix)
    return written


def _compare_group(runs, names, directory: str, prefix: str) -> List[str]:
    """Write the comparison figures of runs that share their joints and inputs."""
    written = []
    first = runs[0]
    for j, joint in enumerate(first.joint_names):
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        axes[0].plot(first.time, first.ref_position[:, j], 'k', label='desired', linewidth=1.5)
        for run, name in zip(runs, names):
            axes[0].plot(run.time, run.position[:, j], '--', label=name, linewidth=1.0)
            axes[1].plot(run.time, run.error[:, j], label=name, linewidth=1.0)
        unit = joint_unit(joint, first.descriptor)
        axes[0].set(ylabel=f'{joint} [{unit}]', title=f'{joint}: comparison')
        axes[1].set(xlabel='time [s]', ylabel=f'error [{unit}]')
        axes[0].legend(fontsize=8)
        written.append(_save(fig, directory, f'{prefix}{joint}.png'))
    for i in range(len(input_names(first))):
        fig, axes = plt.subplots(figsize=(7, 3.2))
        for run, name in zip(runs, names):
            axes.plot(run.time, run.effort[:, i], label=name, linewidth=0.8)
        axes.set(xlabel='time [s]', ylabel=f'u{i} [{effort_unit(first.descriptor)}]',
                 title=f'Control input u{i}: comparison')
        axes.legend(fontsize=8)
        written.append(_save(fig, directory, f'{prefix}effort_u{i}.png'))
    return written
