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

A figure is given only where its definition holds for the signal; otherwise
it is NaN and ``undefined`` says why.  The delay, rise and peak figures need
a signal that starts where the reference starts (within the band of the
span): a signal that starts elsewhere does not answer the same change (the
pendulum's rate from rest against a cosine reference gave 855 % overshoot).
The peak time needs a largest excursion inside the window, not at its end (a
monotone response is still rising there), and so does the overshoot of a
signal past its target at the end.  For a falling signal (target
below the start) the peak is a trough; ``extremum`` says which.

Sinusoidal references have figures of their own (``sinusoid_figures``): the
amplitude ratio and phase lag of the actual signal's least-squares sinusoid
at the reference's frequency against the desired one's, and the RMS error,
over the run after its transient.
"""

import math
from typing import Optional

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


#: the figures whose definition needs the signal to start where its reference starts
STEP_FIGURES = ('delay_time', 'rise_time', 'peak_time', 'overshoot_pct')


def response_figures(time: np.ndarray, values: np.ndarray, initial: float, target: float,
                     band: float = 0.02, definition: str = 'standard',
                     reference_initial: Optional[float] = None) -> dict:
    """
    Return delay, rise, peak and settling time and overshoot of ``values``.

    Taken about ``initial`` (the signal's own start, or the reference's) and
    ``target``; ``reference_initial``, when given, is where the reference
    starts.  ``undefined`` maps each NaN figure to the reason.
    """
    time = time - time[0]
    span = target - initial
    nan = float('nan')
    if span == 0 or len(time) < 2:
        return {'delay_time': nan, 'rise_time': nan, 'peak_time': nan,
                'overshoot_pct': nan, 'settling_time': nan, 'extremum': None,
                'undefined': dict.fromkeys(STEP_FIGURES + ('settling_time',),
                                           'the reference does not move in the window')}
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
    delay_level = 10 if definition == 'thesis' else 50
    if definition == 'thesis':
        t50, t10 = t10, 0.0
    figures = {
        'delay_time': t50,
        'rise_time': t90 - t10,
        'peak_time': float(time[peak_index]),
        'overshoot_pct': float(max(0.0, (progress[peak_index] - 1.0) * 100.0)),
        'settling_time': settling,
        'extremum': 'peak' if span > 0 else 'trough',
    }
    undefined = {}
    if math.isnan(figures['delay_time']):
        undefined['delay_time'] = f'never covers {delay_level} % of the way to the target'
    if math.isnan(figures['rise_time']):
        undefined['rise_time'] = 'never covers 90 % of the way to the target'
    if peak_index == len(time) - 1:
        reason = f'no {figures["extremum"]} inside the window: still moving at its end'
        undefined['peak_time'] = reason
        if progress[peak_index] > 1.0:  # past the target and still going: how far, unknown
            undefined['overshoot_pct'] = reason
    if reference_initial is not None and \
            abs(float(values[0]) - reference_initial) > band * abs(span):
        reason = (f'starts at {float(values[0]):.4g}, not where the reference starts '
                  f'({reference_initial:.4g}): no response to the same change')
        undefined.update({figure: reason for figure in STEP_FIGURES})
    if math.isnan(settling):
        undefined['settling_time'] = f'not within {band * 100:g} % of the target at the window end'
    for figure in undefined:
        figures[figure] = nan
    figures['undefined'] = undefined
    return figures


def sinusoid(time: np.ndarray, values: np.ndarray, omega: float) -> tuple:
    """Return (amplitude, phase [rad], offset) of the least-squares a sin(wt + p) + c."""
    basis = np.column_stack([np.sin(omega * time), np.cos(omega * time), np.ones_like(time)])
    (a, b, c), *_ = np.linalg.lstsq(basis, values, rcond=None)
    return float(np.hypot(a, b)), float(np.arctan2(b, a)), float(c)


def sinusoid_figures(time: np.ndarray, actual: np.ndarray, desired: np.ndarray,
                     omega: float) -> dict:
    """
    Return the actual signal's amplitude ratio and phase lag [deg] against the desired.

    Both fitted as sinusoids at ``omega`` (``sinusoid``) over the samples
    given (the caller leaves out the transient); a positive lag is the actual
    signal behind the desired.  Also the RMS tracking error over them.
    """
    amplitude, phase, _ = sinusoid(time, actual, omega)
    desired_amplitude, desired_phase, _ = sinusoid(time, desired, omega)
    lag = math.degrees(desired_phase - phase)
    lag = (lag + 180.0) % 360.0 - 180.0
    ratio = amplitude / desired_amplitude if desired_amplitude > 0 else float('nan')
    return {'amplitude_ratio': ratio, 'phase_lag_deg': lag,
            'rmse': float(np.sqrt(np.mean((desired - actual) ** 2)))}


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
