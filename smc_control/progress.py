"""Progress lines on stderr for long work: share done, rate and time left."""

import sys
import time


class Progress:
    """
    Report a fraction done, at most every ``interval`` seconds.

    Each line gives the share done, the time elapsed and, once the rate is
    known, the time left and, with ``total`` and ``unit``, the rate in those
    units (``Progress('simulating', total=10000, unit='steps')``).
    """

    def __init__(self, label: str, stream=None, interval: float = 0.5, enabled: bool = True,
                 total: float = None, unit: str = ''):
        """Start the clock."""
        self.label = label
        self.stream = stream or sys.stderr
        self.interval = interval
        self.enabled = enabled
        self.total = total
        self.unit = unit
        self._last = 0.0
        self._mark = None
        self._start = time.monotonic()
        self._tty = hasattr(self.stream, 'isatty') and self.stream.isatty()

    def line(self, fraction: float, elapsed: float = None) -> str:
        """
        Return the line for ``fraction`` done after ``elapsed`` seconds (default: so far).

        The rate, and with it the time left, is measured from the first line
        on: the work before it may include a start-up (a compile, a pool of
        processes), so the first line gives neither, unless the work is done.
        """
        if elapsed is None:
            elapsed = time.monotonic() - self._start
        text = f'{self.label}: {100.0 * fraction:5.1f}% in {elapsed:.1f} s'
        if self._mark is None:
            self._mark = (elapsed, fraction)
        since, done = self._mark
        if fraction >= 1.0 and elapsed > 0.0:
            speed = fraction / elapsed
        elif elapsed > since and fraction > done:
            speed = (fraction - done) / (elapsed - since)
            text += f', {(1.0 - fraction) / speed:.1f} s left'
        else:
            return text
        if self.total:
            rate = speed * self.total
            shown = f'{rate:,.0f}' if rate >= 100 else f'{rate:.3g}'
            text += f' ({shown} {self.unit}/s)'
        return text

    def __call__(self, fraction: float) -> None:
        """Report ``fraction`` (0 to 1) done."""
        now = time.monotonic()
        if not self.enabled or (now - self._last < self.interval and fraction < 1.0):
            return
        self._last = now
        end = '\r' if self._tty and fraction < 1.0 else '\n'
        self.stream.write(self.line(fraction, now - self._start) + end)
        self.stream.flush()
