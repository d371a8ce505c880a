"""
Response figures of the thesis's tables 5.2, 5.4 to 5.7, with their definitions.

The thesis tabulates delay, rise and peak time, peak overshoot and settling
time for actual and desired signals without defining them.  Here they are the
standard step-response figures (Ogata, *Modern Control Engineering*), taken
about the signal's initial value y0 and a target level y_f:

* delay time t_d: first time the signal covers 50 % of the way from y0 to y_f;
* rise time t_r: time from 10 % to 90 % of the way;
* peak time t_p: time of the largest excursion in the direction of y_f;
* peak overshoot: (peak - y_f) / (y_f - y0) x 100 %, clipped at 0;
* settling time t_s: time after which the signal stays within 2 % of
  |y_f - y0| around y_f.

For a step reference y_f is the final value.  For a sine the target level is
the desired signal's first extremum (its first peak), the same for the actual
and the desired signal, and the window lasts twice the time to that extremum,
so the
desired signal has zero overshoot by construction and the actual one's
overshoot is how far its first peak exceeds the desired one.  Times are from
the window start.  A figure that is never reached is NaN.

``definition='thesis'`` gives the variant whose numbers come closest to the
thesis's own tables (see docs/REPRODUCTION.md): delay time = time to 10 % of
the way, rise time = time from the window start to 90 %.
"""

import numpy as np


def _first_crossing(time, progress, level):
    index = np.flatnonzero(progress >= level)
    if index.size == 0:
        return float('nan')
    i = index[0]
    if i == 0:
        return float(time[0])
    # linear interpolation between the samples around the crossing
    p0, p1 = progress[i - 1], progress[i]
    frac = (level - p0) / (p1 - p0) if p1 != p0 else 0.0
    return float(time[i - 1] + frac * (time[i] - time[i - 1]))


def response_figures(time: np.ndarray, values: np.ndarray, initial: float, target: float,
                     band: float = 0.02, definition: str = 'standard') -> dict:
    """Return delay, rise, peak and settling time and overshoot of ``values``."""
    time = time - time[0]
    span = target - initial
    nan = float('nan')
    if span == 0 or len(time) < 2:
        return {'delay_time': nan, 'rise_time': nan, 'peak_time': nan,
                'overshoot_pct': nan, 'settling_time': nan}
    progress = (values - initial) / span
    t10, t50, t90 = (_first_crossing(time, progress, lv) for lv in (0.1, 0.5, 0.9))
    peak_index = int(np.argmax(progress))
    outside = np.flatnonzero(np.abs(progress - 1.0) > band)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == len(time) - 1:
        settling = nan
    else:
        settling = float(time[outside[-1] + 1])
    if definition == 'thesis':
        t50, t10 = t10, 0.0
    return {
        'delay_time': t50,
        'rise_time': t90 - t10,
        'peak_time': float(time[peak_index]),
        'overshoot_pct': float(max(0.0, (progress[peak_index] - 1.0) * 100.0)),
        'settling_time': settling,
    }


def target_window(time: np.ndarray, desired: np.ndarray) -> tuple:
    """
    Return (initial, target, end index) for the response window of ``desired``.

    A step (piecewise constant desired signal) targets its final value over
    the whole window; otherwise the target is the desired signal's first
    extremum and the window lasts twice the time to it.
    """
    initial = float(desired[0])
    slope = np.diff(desired)
    if np.allclose(slope, 0.0, atol=1e-12) or np.count_nonzero(np.abs(slope) > 1e-12) <= 2:
        return initial, float(desired[-1]), len(time)
    direction = np.sign(slope[np.flatnonzero(np.abs(slope) > 1e-12)[0]])
    turns = np.flatnonzero(np.sign(slope) == -direction)
    peak = turns[0] if turns.size else len(desired) - 1
    target = float(desired[peak])
    end = min(len(time), peak + max(1, peak) + 1)
    return initial, target, end
