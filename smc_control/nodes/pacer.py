"""
Wall-clock pacing of the plant's steps: one period of dt / real_time_factor each.

A realtime run that falls more than ten periods behind restarts its pace from
now instead of racing to catch up (simulated time then runs slower than the
wall clock; no step is skipped); a lockstep run with ``real_time_factor`` > 0 is slowed to
that pace once each step is answered.
"""

import math
import time

#: wall seconds between two warnings that the run fell behind
WARN_PERIOD = 5.0


class Pacer:
    """The wall-clock deadline of the current step."""

    def __init__(self, period: float, logger, skip_ahead: bool):
        """Pace at ``period`` wall seconds a step (0: as fast as answers come)."""
        self.period = period
        self.logger = logger
        self.skip_ahead = skip_ahead
        self.deadline = time.monotonic()
        self._warned_at = -math.inf

    def start(self) -> float:
        """Start the clock now; return the wall time it started at."""
        self.deadline = time.monotonic()
        return self.deadline

    def next_step(self) -> None:
        """Move the deadline one period on (skipping ahead when far behind)."""
        self.deadline += self.period
        now = time.monotonic()
        if self.skip_ahead and now > self.deadline + 10 * self.period:
            # throttled here, not by rclpy: its throttle_duration_sec inspects the caller's
            # stack on every call, even one it suppresses, and a loop that is behind cannot
            # spare that
            if now - self._warned_at >= WARN_PERIOD:
                self._warned_at = now
                self.logger.warn(f'falling behind real time ({now - self.deadline:.3f} s '
                                 f'late): a step takes longer than {self.period * 1e3:g} ms '
                                 'here, so simulated time now runs slower than the wall clock '
                                 '(no step is skipped; the pace restarts from now)')
            self.deadline = now + self.period

    def spin_until_deadline(self, executor, stopped, served) -> None:
        """
        Serve callbacks until the deadline, and at least everything already waiting.

        ``served()`` counts the callbacks served so far, ``stopped()`` ends early.
        """
        waited = False
        while not stopped():
            remaining = self.deadline - time.monotonic()
            if remaining <= 0:
                break
            executor.spin_once(timeout_sec=remaining)
            waited = True
        # behind schedule the loop above does nothing: still take what has arrived (a
        # zero-timeout wait costs a step's worth, so not when the loop above has waited)
        while not stopped() and not waited:
            before = served()
            executor.spin_once(timeout_sec=0.0)
            if served() == before:
                break
