"""
What a closed loop gives back: a run's signals, a batch's metrics, and their accumulators.

:class:`SimulationResult` holds one run sampled once per control period
(``single.simulate``); :class:`BatchResult` the per-member metrics of a batch
(``batch.simulate_batch``), which either batch loop (numpy or compiled)
accumulates as :class:`Sums`.
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from ..config import RunConfig


@dataclass
class SimulationResult:
    """Sampled signals of one run, one row per control step."""

    config: RunConfig
    time: np.ndarray
    state: np.ndarray
    command: np.ndarray
    effort: np.ndarray
    ref_position: np.ndarray
    ref_velocity: np.ndarray
    ref_acceleration: np.ndarray
    internals: np.ndarray
    labels: Tuple[str, ...]
    #: whether the law was evaluated at every RK4 stage (``single.simulate(continuous=)``)
    continuous: bool = False
    #: a run that swapped controllers (``single.simulate_schedule``): (first step,
    #: controller, its internals' labels, its internals) of each stretch; ``internals``
    #: and ``labels`` are then the first stretch's
    segments: Tuple = ()

    @property
    def n_joints(self) -> int:
        """Return the number of joints (positions in the state)."""
        return self.ref_position.shape[1]

    def position(self) -> np.ndarray:
        """Joint positions, shape (N, n_joints)."""
        return self.state[:, :self.n_joints]

    def velocity(self) -> np.ndarray:
        """Joint velocities, shape (N, n_joints)."""
        return self.state[:, self.n_joints:]


@dataclass
class BatchResult:
    """Per-member metrics (always) and trajectories (when recorded)."""

    time: np.ndarray
    rmse: np.ndarray
    itae: np.ndarray
    effort_peak: np.ndarray
    chattering: np.ndarray
    diverged: np.ndarray
    diverged_at: np.ndarray
    state: Optional[np.ndarray] = None
    effort: Optional[np.ndarray] = None
    #: per envelope sample and joint, over the members still running: the minimum, maximum
    #: and sum of the tracking error and their count, shape (T, 4, n_joints)
    envelope_parts: Optional[np.ndarray] = None
    envelope_time: Optional[np.ndarray] = None

    @property
    def error_envelope(self) -> Optional[np.ndarray]:
        """Return the tracking error's minimum, mean and maximum over the running members."""
        if self.envelope_parts is None:
            return None
        low, high, total, count = (self.envelope_parts[:, i] for i in range(4))
        with np.errstate(invalid='ignore', divide='ignore'):
            return np.stack((low, total / count, high), axis=1)


def merge(results: Sequence[BatchResult]) -> BatchResult:
    """
    Return the batch of ``results`` one after the other (chunks of one study, in order).

    Member metrics are concatenated; envelopes combine (minimum of minima,
    sums and counts added in order), so that a study split into chunks gives
    what it gives in one batch.
    """
    first = results[0]
    joined = {name: np.concatenate([getattr(r, name) for r in results])
              for name in ('rmse', 'itae', 'effort_peak', 'chattering', 'diverged',
                           'diverged_at')}
    parts = None
    if first.envelope_parts is not None:
        stacked = np.stack([r.envelope_parts for r in results])
        # a chunk with no member running at a sample has NaN bounds there: fmin/fmax skip them
        parts = np.stack((np.fmin.reduce(stacked[:, :, 0]), np.fmax.reduce(stacked[:, :, 1]),
                          stacked[:, :, 2].sum(axis=0), stacked[:, :, 3].sum(axis=0)), axis=1)
    return BatchResult(first.time, **joined, envelope_parts=parts,
                       envelope_time=first.envelope_time)


@dataclass
class Sums:
    """
    What a batch loop accumulates per member (numpy's here, or the compiled one).

    Sums over the counted samples (t >= metrics_from) of the squared error and
    of (t - t0)|e| dt per joint, the first and last squared errors and the last
    weighted error (None when nothing was counted), the peak effort and the
    effort's total variation per input; the recorded trajectories; the
    envelope parts per envelope sample (``envelope_part``) and their times.
    """

    squared: np.ndarray
    itae: np.ndarray
    first_sq: Optional[np.ndarray]
    last_sq: Optional[np.ndarray]
    last_weighted: Optional[np.ndarray]
    peak: np.ndarray
    variation: np.ndarray
    counted: int
    states: Optional[np.ndarray] = None
    efforts: Optional[np.ndarray] = None
    envelope: Sequence = ()
    envelope_time: Sequence = ()


def envelope_part(error: np.ndarray, running: np.ndarray) -> np.ndarray:
    """
    Return (4, n_joints): min, max, sum and count of the running members' errors.

    error (..., B, n_joints) and running (..., B) may carry leading sample
    axes: the result then has them too, (..., 4, n_joints).
    """
    mask = running[..., None]
    count = np.broadcast_to(mask, error.shape).sum(axis=-2).astype(float)
    low = np.where(mask, error, np.inf).min(axis=-2)
    high = np.where(mask, error, -np.inf).max(axis=-2)
    empty = count == 0
    low[empty], high[empty] = np.nan, np.nan
    return np.stack((low, high, np.where(mask, error, 0.0).sum(axis=-2), count), axis=-2)
