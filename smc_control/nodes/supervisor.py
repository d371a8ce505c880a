"""
Which effort the plant applies each step, and how the commands behaved (no ROS).

The plant node offers every command it receives here.  A command with the
wrong length or a non-finite value is rejected and never reaches the
integrator.  A valid command answers a step: a stamped one the step of its
stamp, a plain one the step during which it arrives (the state of step k is
out, that of k+1 is not).  It is *fresh* for step k when it answers k (in
lockstep the plant waits for it); otherwise the latest valid command of the
active controller is held and the step counts as *late*, or as *missing* when
that controller has sent nothing yet.  A stamped command older than the one
held (a resent answer that arrived after the next) is *stale*: counted, not
held.  After ``watchdog_periods`` steps without a command the watchdog
applies zero effort until commands return.  Command latencies are kept in a fixed-size
histogram (:class:`LatencyHistogram`), so an endless run uses bounded memory.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, Optional, Tuple

import numpy as np

#: labels of the per-step loop statistics (the plant's /<plant>/loop_stats topic);
#: ``publishers`` counts the publishers of the active controller's command topic
#: ``extra``: valid commands beyond one a step from a controller (another plant of this name,
#: or a second publisher, answers on the same topic); ``namesakes``: nodes of the plant's name
STAT_LABELS = ('latency', 'fresh', 'late', 'missing', 'rejected', 'watchdog', 'publishers',
               'extra', 'namesakes')


class LatencyHistogram:
    """
    Latencies in logarithmic bins of relative width ``resolution``, in fixed memory.

    Quantiles are read back to within that relative resolution; count, sum
    and the extremes are exact.
    """

    def __init__(self, low: float = 1e-6, high: float = 1e3, resolution: float = 1e-3):
        """Cover from ``low`` to ``high`` seconds; values outside land in the end bins."""
        self.low, self.growth = low, math.log1p(resolution)
        self.bins = np.zeros(int(math.ceil(math.log(high / low) / self.growth)) + 1,
                             dtype=np.int64)
        self.count, self.total = 0, 0.0
        self.minimum, self.maximum = math.inf, -math.inf

    def add(self, value: float) -> None:
        """Count one latency [s]."""
        index = int(math.log(value / self.low) / self.growth) if value > self.low else 0
        self.bins[min(index, self.bins.size - 1)] += 1
        self.count += 1
        self.total += value
        self.minimum, self.maximum = min(self.minimum, value), max(self.maximum, value)

    def quantile(self, q: float) -> float:
        """Return the quantile at q, from 0 to 1: the geometric middle of its bin."""
        if not self.count:
            return math.nan
        index = int(np.searchsorted(np.cumsum(self.bins), q * self.count, side='left'))
        middle = self.low * math.exp(self.growth * (index + 0.5))
        return min(max(middle, self.minimum), self.maximum)


@dataclass
class _Latest:
    effort: np.ndarray
    step: int
    arrival: float


@dataclass
class EffortSupervisor:
    """Validate commands, hold the latest per controller, decide each step's effort."""

    n_inputs: int
    watchdog_periods: int
    latest: Dict[str, _Latest] = field(default_factory=dict)
    late: int = 0
    missing: int = 0
    rejected: int = 0
    extra: int = 0
    namesakes: int = 1
    watchdog_trips: int = 0
    stale: int = 0
    publishers: int = 0
    most_publishers: int = 0
    latencies: LatencyHistogram = field(default_factory=LatencyHistogram)
    _watchdog_on: bool = False

    @property
    def watchdog_on(self) -> bool:
        """Whether the watchdog holds the effort at zero now."""
        return self._watchdog_on

    def observe_publishers(self, count: int) -> bool:
        """Note how many publishers the active command topic has; True if more than one."""
        self.publishers = count
        self.most_publishers = max(self.most_publishers, count)
        return count > 1

    def outdated(self, controller: str, step: int) -> bool:
        """Say (and count) whether a command answering ``step`` is older than the one held."""
        held = self.latest.get(controller)
        if held is not None and step < held.step:
            self.stale += 1
            return True
        return False

    def offer(self, controller: str, data, step: int, arrival: float) -> Optional[str]:
        """
        Store a command that answers ``step``; return the reason if it is rejected.

        ``data`` is the command's values, or None for bytes that decode to no command.
        """
        if data is None:
            self.rejected += 1
            return f'command from {controller} could not be decoded'
        values = [float(v) for v in data]  # a handful of numbers: cheaper than numpy
        if len(values) != self.n_inputs:
            self.rejected += 1
            return (f'command from {controller} has {len(values)} values, '
                    f'expected {self.n_inputs}')
        if not all(map(math.isfinite, values)):
            self.rejected += 1
            return f'command from {controller} is not finite: {values}'
        held = self.latest.get(controller)
        if held is not None and held.step == step and held.effort.tolist() != values:
            self.extra += 1  # a second, different answer to this step: not attributable
        self.latest[controller] = _Latest(np.array(values), step, arrival)
        return None

    def decide(self, controller: Optional[str], step: int,
               published: float) -> Tuple[np.ndarray, tuple]:
        """Return the effort for ``step`` and its loop statistics row (STAT_LABELS order)."""
        zero = np.zeros(self.n_inputs)
        if controller is None:  # the passive plant
            return zero, (math.nan, 1.0, self.late, self.missing, self.rejected, 0.0,
                          float(self.publishers), self.extra, float(self.namesakes))
        entry = self.latest.get(controller)
        fresh = entry is not None and entry.step == step
        latency = math.nan
        if fresh:
            latency = entry.arrival - published
            self.latencies.add(latency)
        elif entry is None:
            self.missing += 1
        else:
            self.late += 1
        silent = entry is None or step - entry.step >= self.watchdog_periods
        if silent and entry is not None and not self._watchdog_on:
            self.watchdog_trips += 1
        self._watchdog_on = silent and entry is not None
        effort = zero if (entry is None or self._watchdog_on) else entry.effort
        row = (latency, float(fresh), self.late, self.missing, self.rejected,
               float(self._watchdog_on), float(self.publishers), self.extra,
               float(self.namesakes))
        return effort, row
