"""The plant's wall-clock pacing: a run that falls behind restarts its pace and says so."""

import time

from smc_control.nodes import pacer
from smc_control.nodes.pacer import Pacer


class Said:
    """A logger that keeps what it is asked to say (the pacer is given its logger)."""

    def __init__(self):
        self.warnings = []

    def warn(self, text, **options):
        self.warnings.append((text, options))


def test_a_run_far_behind_restarts_its_pace_and_says_so_once_per_warn_period(monkeypatch):
    said = Said()
    paced = Pacer(0.001, said, skip_ahead=True)
    for _ in range(200):  # 200 steps, each found a second behind its deadline
        paced.deadline = time.monotonic() - 1.0
        paced.next_step()
        assert paced.deadline > time.monotonic() - 0.001  # the pace restarts from now
    # rclpy's own throttle would be asked every time (and pay for it): the pacer asks once
    assert len(said.warnings) == 1
    text, options = said.warnings[0]
    assert 'falling behind real time' in text and options == {}
    monkeypatch.setattr(pacer, 'WARN_PERIOD', 0.0)  # a warn period later, behind: said again
    paced.deadline = time.monotonic() - 1.0
    paced.next_step()
    assert len(said.warnings) == 2


def test_lockstep_pacing_never_skips_ahead_nor_warns():
    said = Said()
    paced = Pacer(0.001, said, skip_ahead=False)
    start = paced.deadline = time.monotonic() - 1.0
    paced.next_step()
    assert paced.deadline == start + 0.001 and said.warnings == []
