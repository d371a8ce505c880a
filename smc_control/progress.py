"""Progress lines on stderr for long work."""

import sys
import time


class Progress:
    """Report a fraction done as a percentage, at most every ``interval`` seconds."""

    def __init__(self, label: str, stream=None, interval: float = 0.5, enabled: bool = True):
        """Start the clock."""
        self.label = label
        self.stream = stream or sys.stderr
        self.interval = interval
        self.enabled = enabled
        self._last = 0.0
        self._start = time.monotonic()
        self._tty = hasattr(self.stream, 'isatty') and self.stream.isatty()

    def __call__(self, fraction: float) -> None:
        """Report ``fraction`` (0 to 1) done."""
        now = time.monotonic()
        if not self.enabled or (now - self._last < self.interval and fraction < 1.0):
            return
        self._last = now
        end = '\r' if self._tty and fraction < 1.0 else '\n'
        self.stream.write(f'{self.label}: {100.0 * fraction:5.1f}% '
                          f'({now - self._start:.1f} s){end}')
        self.stream.flush()
