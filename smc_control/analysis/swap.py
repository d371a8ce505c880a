"""
The verdict on a controller swap: chattering and tracking before and after it.

Both sides are judged in steady state, on windows of equal standing: ``before``
is the last ``window`` seconds before the swap, ``after`` runs from
``transition`` seconds after the swap to the end of the run.  Chattering is the
total variation rate of each effort, RMSE that of each joint's tracking error
(``analysis.metrics``).
"""

import math

from . import metrics


def swap_verdict(run, transition: float = 1.0, window: float = 2.0) -> dict:
    """Return the verdict on the first switch of ``run``; ValueError if there is none."""
    if len(run.switches) < 2:
        raise ValueError('the run has no controller switch')
    t_switch, after_name = run.switches[1]
    before_name = run.switches[0][1]
    before = (run.time >= t_switch - window) & (run.time < t_switch)
    after = run.time >= t_switch + transition
    if not before.any() or after.sum() < 2:
        raise ValueError(f'the switch at {t_switch:.3f} s leaves no {window:g} s before it or '
                         f'{transition:g} s after it')
    n_inputs = run.effort.shape[1]

    def side(mask, name):
        time = run.time[mask]
        return {'controller': name, 't_start': float(time[0]), 't_end': float(time[-1]),
                'chattering': [metrics.total_variation_rate(run.effort[mask, i], time)
                               for i in range(n_inputs)],
                'rmse': [metrics.rmse(run.error[mask, j], time)
                         for j in range(len(run.joint_names))]}
    verdict = {'switch_time': float(t_switch), 'before': side(before, before_name),
               'after': side(after, after_name)}
    verdict['chattering_ratio'] = [b / a if a > 0 else math.inf for b, a in zip(
        verdict['before']['chattering'], verdict['after']['chattering'])]
    verdict['rmse_ratio'] = [a / b if b > 0 else math.inf for a, b in zip(
        verdict['after']['rmse'], verdict['before']['rmse'])]
    return verdict


def verdict_lines(verdict: dict, joint_names, unit: str = 'rad') -> list:
    """Return the three-line verdict: chattering, then RMSE per joint, before and after."""
    before, after = verdict['before'], verdict['after']
    chattering = ', '.join(f'u{i} {b:.4g} -> {a:.4g} ({r:.3g}x less)' for i, (b, a, r) in
                           enumerate(zip(before['chattering'], after['chattering'],
                                         verdict['chattering_ratio'])))
    head = (f'{before["controller"]} -> {after["controller"]} at '
            f't = {verdict["switch_time"]:.3f} s')
    lines = [f'{head}: chattering [effort units/s] {chattering}']
    for j, joint in enumerate(joint_names):
        ratio = verdict['rmse_ratio'][j]
        lines.append(f'{joint} RMSE [{unit}]: {before["rmse"][j]:.3g} before '
                     f'({before["t_start"]:.1f}-{before["t_end"]:.1f} s), '
                     f'{after["rmse"][j]:.3g} after ({after["t_start"]:.1f}-'
                     f'{after["t_end"]:.1f} s): {ratio:.3g}x')
    if len(lines) > 3:  # more than two joints: one line for all of them
        lines = lines[:1] + ['; '.join(lines[1:])]
    return lines
