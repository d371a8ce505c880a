"""
Tracking and control metrics on uniformly or non-uniformly sampled signals.

Integrals use the trapezoidal rule over the samples' own times, so the
results do not depend on the sampling rate (tests check them on signals with
closed-form answers).  Time-weighted integrals weight by the time since the
start of the window.
"""

import numpy as np


def _integral(values: np.ndarray, time: np.ndarray) -> float:
    if len(time) < 2:
        return 0.0
    return float(np.trapezoid(values, time))  # the formula of scipy's, to the bit


def rmse(error: np.ndarray, time: np.ndarray) -> float:
    """Root mean square over the window, sqrt(1/T integral e^2 dt)."""
    span = time[-1] - time[0]
    if span <= 0:
        return float(np.sqrt(np.mean(error ** 2)))
    return float(np.sqrt(_integral(error ** 2, time) / span))


def max_abs(error: np.ndarray) -> float:
    """Largest |e|."""
    return float(np.max(np.abs(error)))


def iae(error: np.ndarray, time: np.ndarray) -> float:
    """Integral of |e| dt."""
    return _integral(np.abs(error), time)


def ise(error: np.ndarray, time: np.ndarray) -> float:
    """Integral of e^2 dt."""
    return _integral(error ** 2, time)


def itae(error: np.ndarray, time: np.ndarray) -> float:
    """Integral of (t - t0) |e| dt."""
    return _integral((time - time[0]) * np.abs(error), time)


def steady_state_error(error: np.ndarray, time: np.ndarray, fraction: float = 0.1) -> float:
    """Mean |e| over the last ``fraction`` of the window."""
    start = time[-1] - fraction * (time[-1] - time[0])
    tail = time >= start
    return float(np.mean(np.abs(error[tail])))


def settling_time(error: np.ndarray, time: np.ndarray, band: float) -> float:
    """Time from the window start after which |e| stays within ``band`` (NaN if never)."""
    outside = np.flatnonzero(np.abs(error) > band)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(time) - 1:
        return float('nan')
    return float(time[last + 1] - time[0])


def total_variation_rate(effort: np.ndarray, time: np.ndarray) -> float:
    """Chattering index: total variation of u per second, sum |u[k+1] - u[k]| / T."""
    span = time[-1] - time[0]
    if span <= 0:
        return 0.0
    return float(np.sum(np.abs(np.diff(effort))) / span)


def high_frequency_share(effort: np.ndarray, time: np.ndarray, cutoff_hz: float) -> float:
    """Share of the effort's power (mean removed) above ``cutoff_hz``, from a periodogram."""
    from scipy import signal  # a second's import: only the commands that report the share
    if len(effort) < 4:
        return 0.0
    rate = (len(time) - 1) / (time[-1] - time[0])
    freqs, power = signal.periodogram(effort - np.mean(effort), fs=rate)
    total = np.sum(power)
    if total <= 0:
        return 0.0
    return float(np.sum(power[freqs > cutoff_hz]) / total)


def control_metrics(effort: np.ndarray, time: np.ndarray, cutoff_hz: float) -> dict:
    """RMS and peak effort, integral of u^2, chattering index and high-frequency share."""
    return {
        'effort_rms': rmse(effort, time),
        'effort_peak': max_abs(effort),
        'effort_min': float(np.min(effort)),
        'effort_max': float(np.max(effort)),
        'effort_energy': ise(effort, time),
        'chattering': total_variation_rate(effort, time),
        'hf_share': high_frequency_share(effort, time, cutoff_hz),
    }


def tracking_metrics(error: np.ndarray, time: np.ndarray, band: float) -> dict:
    """RMSE, max |e|, IAE, ISE, ITAE, steady-state error and settling time into ``band``."""
    return {
        'rmse': rmse(error, time),
        'max_abs_error': max_abs(error),
        'iae': iae(error, time),
        'ise': ise(error, time),
        'itae': itae(error, time),
        'steady_state_error': steady_state_error(error, time),
        'settling_time': settling_time(error, time, band),
        'settling_band': band,
    }
