"""
The accuracy each switching law reaches at each sampling period.

``smc_control sampling`` runs the thesis arm's SMC (3.41 to 3.54) with each
switching function at control periods from 10 ms to 0.05 ms, from a state on
the reference so that the window measured is the sliding phase, and gives the
steady mean |s| and RMS tracking error against the period with the slope of
their least-squares line on log-log axes.  Sliding-mode theory predicts
|s| = O(dt) for first-order sign SMC and O(dt^2) for super-twisting (Levant's
real sliding of order two); a boundary layer holds s within its own width at
any period, the implicit law lands s on the surface up to what the
one-period prediction leaves (O(dt^2)), and implicit_tde, which also cancels
the last period's drift, to what changes from one period to the next
(O(dt^2) or better; ``controllers.switching``).
"""

import math
import os
from typing import Dict, List, Sequence

import numpy as np

from ..analysis.units import joint_unit

#: the control periods [s], coarse to fine
PERIODS = (1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 5e-5)
#: the switching functions compared, with what theory predicts for |s|
LAWS = {'sign': 'O(dt)', 'saturation': 'within the layer', 'super_twisting': 'O(dt^2)',
        'implicit': 'on the surface', 'implicit_tde': 'O(dt^2) or better'}
#: [q1, q2, dq1, dq2]: on the reference of sin(pi t) and cos(pi t) at t = 0 but for dq1
START = (0.0, 1.0, 0.0, 0.0)


def measure(switching: str, period: float, duration: float) -> Dict[str, float]:
    """Run one law at one period; return the mean |s| and RMS e over the last half."""
    from ..config import build
    from ..loop.single import simulate
    config = build('arm', 'smc', overrides={'rate': 1.0 / period, 'initial_state': START,
                                            'smc.switching': switching})
    result = simulate(config, duration=duration)
    window = result.time >= duration / 2.0
    error = (result.ref_position - result.position())[window]
    return {'s': float(np.mean(np.abs(result.internals[window]))),
            'e': float(np.sqrt(np.mean(error ** 2)))}


def slope(periods: Sequence[float], values: Sequence[float]) -> float:
    """Return the slope of the least-squares line through (log dt, log value)."""
    return float(np.polyfit(np.log(periods), np.log(values), 1)[0])


def study(laws: Sequence[str] = tuple(LAWS), periods: Sequence[float] = PERIODS,
          duration: float = 4.0, progress=None) -> dict:
    """Measure every law at every period; return the figures and the fitted slopes."""
    work = [(law, period) for law in laws for period in periods]
    total, done = sum(1.0 / p for _, p in work), 0.0
    figures = {law: {'s': [], 'e': []} for law in laws}
    for law, period in work:
        measured = measure(law, period, duration)
        for key, value in measured.items():
            figures[law][key].append(value)
        done += 1.0 / period
        if progress:
            progress(done / total)
    for values in figures.values():
        values['slope_s'] = slope(periods, values['s'])
        values['slope_e'] = slope(periods, values['e'])
    return {'system': 'arm', 'controller': 'smc', 'duration': duration,
            'periods': list(periods), 'laws': figures}


def format_table(summary: dict) -> str:
    """Render the study as a text table: mean |s| per law and period, then the slopes."""
    laws = summary['laws']
    lines = [f'arm SMC from {list(START)}, mean |s| [rad/s] (RMS e [{joint_unit("joint1")}] '
             f'in the slopes) over the last half of {summary["duration"]:g} s', '',
             f'{"period [s]":>11s} ' + ' '.join(f'{law:>15s}' for law in laws)]
    for k, period in enumerate(summary['periods']):
        lines.append(f'{period:11.2e} ' + ' '.join(f'{laws[law]["s"][k]:15.3e}'
                                                   for law in laws))
    lines += ['', f'{"slope":>11s} ' + ' '.join(f'{"|s|":>7s} {"e":>7s}' for _ in laws)]
    lines.append(f'{"":>11s} ' + ' '.join(f'{laws[law]["slope_s"]:7.2f} '
                                          f'{laws[law]["slope_e"]:7.2f}' for law in laws))
    lines += ['', 'theory for |s|: ' + ', '.join(f'{law} {LAWS.get(law, "?")}' for law in laws)]
    return '\n'.join(lines)


def plot(summary: dict, directory: str) -> List[str]:
    """Write sampling.png: |s| and e against the period, log-log, each law's slope named."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    os.makedirs(directory, exist_ok=True)
    periods = np.asarray(summary['periods'])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (key, label), axis in zip((('s', 'mean |s| [rad/s]'),
                                   ('e', f'RMS tracking error [{joint_unit("joint1")}]')), axes):
        for (law, values), marker in zip(summary['laws'].items(), 'osD^v'):
            axis.loglog(periods, values[key], marker=marker,
                        label=f'{law} (slope {values["slope_" + key]:.2f})')
        axis.set(xlabel='control period dt [s]', ylabel=label)
        axis.grid(True, which='both', alpha=0.3)
        axis.legend(fontsize=8)
    fig.suptitle('Accuracy of each switching law against the sampling period (arm SMC, '
                 'sliding phase)')
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.13, top=0.9, wspace=0.25)
    path = os.path.join(directory, 'sampling.png')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def check_periods(periods: Sequence[float]) -> None:
    """Refuse periods a run cannot take (the control rate's range) or a fit cannot use."""
    if len(periods) < 2:
        raise ValueError('need at least two --periods to fit a slope')
    if len(set(periods)) != len(periods):
        raise ValueError('--periods repeats a period')
    for period in periods:
        if not (math.isfinite(period) and 1e-5 <= period <= 1.0):
            raise ValueError(f'period {period!r} s is outside [1e-05, 1] s')
