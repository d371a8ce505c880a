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
    """Mark each swap with a dashed line and name the controller of every segment on top."""
    starts = [t for t, _ in run.switches] or [float(run.time[0])]
    names = [name for _, name in run.switches] or list(run.commands)[:1]
    ends = starts[1:] + [float(run.time[-1])]
    for t in starts[1:]:
        axes.axvline(t, color='grey', linestyle='--', linewidth=0.8)
    if len(names) < 2:
        return  # one controller: the title says it
    span = float(run.time[-1] - run.time[0]) or 1.0
    for start, end, name in zip(starts, ends, names):
        axes.text((start + end) / 2, 0.96, name, transform=axes.get_xaxis_transform(),
                  ha='center', va='top', fontsize=9, color='dimgrey',
                  bbox={'facecolor': 'white', 'edgecolor': 'none', 'alpha': 0.8, 'pad': 1},
                  clip_on=True, visible=(end - start) / span > 0.05)


def _legend(axes):
    """Put the legend above the plot, right of the title: not over the curves."""
    axes.legend(loc='lower right', bbox_to_anchor=(1.0, 1.0), ncol=4, frameon=False,
                fontsize=8, borderaxespad=0.2)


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
        axes.set(xlabel='time [s]', ylabel=f'{joint} position [{unit}]')
        axes.set_title(f'Desired and actual {joint}', loc='left')
        _legend(axes)
        _mark_switches(axes, run)
        written.append(_save(fig, directory, f'position_{joint}.png'))

        vel_unit = f'{unit}/s'
        fig, axes = plt.subplots(figsize=(7, 3.2))
        axes.plot(run.time, run.ref_velocity[:, j], label='desired')
        axes.plot(run.time, run.velocity[:, j], '--', label='actual')
        axes.set(xlabel='time [s]', ylabel=f'{joint} velocity [{vel_unit}]')
        axes.set_title(f'Velocity tracking of {joint}', loc='left')
        _legend(axes)
        _mark_switches(axes, run)
        written.append(_save(fig, directory, f'velocity_{joint}.png'))

    fig, axes = plt.subplots(figsize=(7, 3.2))
    for j, joint in enumerate(run.joint_names):  # log: the error after the transient shows
        axes.plot(run.time, np.abs(run.error[:, j]),
                  label=f'{joint} [{joint_unit(joint, run.descriptor)}]')
    axes.set(xlabel='time [s]', ylabel='|e| = |desired - actual|', yscale='log')
    axes.set_title('Tracking error (log scale)', loc='left')
    _legend(axes)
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
            axes.set(xlabel='time [s]', ylabel=f'sliding variable s [{unit}]', yscale='symlog')
            axes.set_title(f'Sliding variable of {controller}', loc='left')
            axes.yaxis.set_major_formatter(PLAIN_TICKS)
            _legend(axes)
            _mark_switches(axes, run)
            written.append(_save(fig, directory, f'sliding_{controller}.png'))
        estimates = _estimates(run, controller, series)
        if estimates:
            rows = sorted({row for row, _ in estimates})
            fig, panels = plt.subplots(len(rows), 1, figsize=(7, 1.2 + 2.0 * len(rows)),
                                       sharex=True, squeeze=False)
            for (row, label), (t, values) in estimates.items():
                panels[rows.index(row), 0].plot(t, values, label=label, linewidth=1.0)
            for row, (axes,) in zip(rows, panels):
                axes.set_ylabel(_estimate_label(run, row), fontsize=8)
                _legend(axes)
                _mark_switches(axes, run)
            panels[-1, 0].set_xlabel('time [s]')
            panels[0, 0].set_title(f'Function approximation by {controller}', loc='left')
            written.append(_save(fig, directory, f'approximation_{controller}.png'))
    return written


def _estimates(run: RunData, controller: str, series) -> Dict[tuple, tuple]:
    """
    Return {(panel, label): (t, values)}: each estimate beside what it estimates.

    An arm's RBF: f_i and f_hat_i of each joint i (thesis 3.60), a panel per
    joint; the pendulum's: f, f_hat and g, g_hat (thesis 4.2), a panel each.
    """
    labels = series.labels
    truth = _true_function(run, controller) if ('f_hat1' in labels or 'g_hat' in labels) \
        else None
    out = {}
    if 'f_hat1' in labels:
        from .report import f_hat_columns
        for i, column in enumerate(f_hat_columns(labels)):
            joint = run.joint_names[i]
            if truth is not None:
                out[(joint, f'f{i + 1}')] = (run.time, truth['f'][:, i])
            out[(joint, f'f_hat{i + 1}')] = (series.time, series.values[:, column])
    elif 'g_hat' in labels:
        for name in ('f', 'g'):
            if truth is not None:
                out[(name, name)] = (run.time, truth[name])
            out[(name, f'{name}_hat')] = (series.time, series.column(f'{name}_hat'))
    return out


def _estimate_label(run: RunData, panel: str) -> str:
    """Return the y label of one approximation panel, with the units of what it shows."""
    if panel == 'f':  # the pendulum's f is an acceleration, g one per unit force (4.2)
        return 'f [rad/s^2]'
    if panel == 'g':
        return 'g [rad/(N s^2)]'
    return f'{panel}: f, f_hat [{effort_unit(run.descriptor)}]'  # a torque (3.60)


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
