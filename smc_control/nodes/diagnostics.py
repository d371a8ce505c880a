"""
The plant's loop on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), once a wall second.

As ros2_control's controller manager reports its update loop, the plant node
reports its own: the step rate it achieves against the control rate, fresh,
late and missing commands, rejected messages, watchdog trips, command latency
percentiles and extra publishers on the active command topic.  Each figure is
given over the last report's window and, where it is a count, since the start.
Level: ERROR while the watchdog holds the effort at zero, WARN when a command
in the window was late, missing or rejected or a second publisher appeared,
OK otherwise.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

#: wall seconds between two reports
PERIOD = 1.0
COUNTS = ('late', 'missing', 'rejected', 'watchdog_trips')


class LoopDiagnostics:
    """Build the plant's diagnostics report from its supervisor's counters."""

    def __init__(self, node_name: str, rate: float, mode: str):
        """Start the first window now."""
        self.name = f'{node_name}: control loop'
        self.rate, self.mode = rate, mode
        self.reported_at = time.monotonic()
        self.steps = 0
        self.fresh = 0
        self.counts = dict.fromkeys(COUNTS, 0)

    def due(self, now: float) -> bool:
        """Whether a report is due at wall time ``now``."""
        return now - self.reported_at >= PERIOD

    def report(self, now: float, stamp, steps: int, supervisor, active: str,
               rejected_messages: int, lost=()) -> DiagnosticArray:
        """
        Return the report of the window ending at ``now`` and start the next one.

        ``lost``: (step, controller, state) of each controller taken out of the loop
        from outside (its lifecycle changed while it was active).
        """
        window = max(now - self.reported_at, 1e-9)
        latencies = supervisor.latencies
        steps_in = steps - self.steps
        fresh_in = latencies.count - self.fresh
        totals = {key: getattr(supervisor, key) for key in COUNTS}
        counts_in = {key: totals[key] - self.counts[key] for key in COUNTS}
        self.reported_at, self.steps, self.fresh, self.counts = now, steps, latencies.count, \
            totals
        fresh_share = fresh_in / steps_in if steps_in else 1.0
        values = {
            'mode': self.mode, 'active controller': active,
            'control rate [Hz]': f'{self.rate:g}',
            'achieved rate [steps/s]': f'{steps_in / window:.1f}',
            'steps': str(steps), 'fresh commands [%]': f'{100.0 * fresh_share:.2f}',
            'publishers on the command topic': str(supervisor.publishers),
            'rejected messages (all topics)': str(rejected_messages),
            'controllers taken out from outside (total)': str(len(lost))}
        for key in COUNTS:
            values[f'{key.replace("_", " ")} (window)'] = str(counts_in[key])
            values[f'{key.replace("_", " ")} (total)'] = str(totals[key])
        for q in (0.5, 0.9, 0.99):
            value = latencies.quantile(q) if latencies.count else float('nan')
            values[f'latency p{round(100 * q)} [ms]'] = f'{1e3 * value:.3f}'
        if supervisor.watchdog_on:
            level, message = DiagnosticStatus.ERROR, 'watchdog: effort held at zero'
        elif lost and active == 'none':
            step, name, state = lost[-1]
            level = DiagnosticStatus.ERROR
            message = f'{name} went {state} from outside at step {step}: zero effort'
        elif any(counts_in[key] for key in ('late', 'missing', 'rejected')) \
                or supervisor.publishers > 1:
            level = DiagnosticStatus.WARN
            message = (f'{100.0 * fresh_share:.2f} % fresh commands, '
                       f'{supervisor.publishers} publishers')
        else:
            level, message = DiagnosticStatus.OK, f'{100.0 * fresh_share:.2f} % fresh commands'
        status = DiagnosticStatus(level=level, name=self.name, message=message,
                                  hardware_id=self.name.split(':')[0],
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp
        return msg
