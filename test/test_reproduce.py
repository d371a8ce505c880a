"""``smc_control reproduce`` on a shortened horizon."""

import math
import os

import pytest
from smc_control.cli import main
from smc_control.reproduce import SCENARIOS, STUDY


@pytest.fixture(scope='module')
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp('reproduce') / 'out'
    assert main(['reproduce', '--out', str(out), '--jobs', '2', '--duration', '2.0']) == 0
    return out


def test_every_scenario_has_its_bag_figures_and_rows(reproduced):
    report = (reproduced / 'REPORT.md').read_text()
    for table in ('Table 5.2', 'Table 5.4', 'Table 5.5', 'Table 5.6', 'Table 5.7'):
        assert f'## {table}' in report
    for scenario in SCENARIOS + STUDY:
        assert (reproduced / 'bags' / scenario.name / 'metadata.yaml').is_file()
        if scenario.study:
            assert f'| {scenario.name.replace("chattering_", "")} |' in report
        else:
            assert f'| {scenario.name} |' in report
            figures = os.listdir(reproduced / 'figures' / scenario.name)
            assert any(f.startswith('position_') for f in figures)
            assert any(f.startswith('effort_') for f in figures)
    assert (reproduced / 'figures' / 'chattering_study.png').is_file()
    assert '## Comparisons the thesis draws' in report


def rows(report, prefix):
    return [line for line in report.splitlines() if line.startswith(prefix)]


def value(row, column):
    cell = row.split('|')[column].strip()
    return math.nan if cell == '-' else float(cell)


def test_reproduced_numbers_within_tolerance(reproduced):
    report = (reproduced / 'REPORT.md').read_text()
    table_52 = report.split('## Table 5.2')[1].split('## Table')[0]
    desired_delay = rows(table_52, '| joint1 | desired | delay_time |')[0]
    # standard delay of sin(pi t): 1/6 s; thesis-style (10 %): asin(0.1)/pi; thesis: 0.03665
    assert value(desired_delay, 4) == pytest.approx(1 / 6, abs=2e-3)
    assert value(desired_delay, 5) == pytest.approx(math.asin(0.1) / math.pi, abs=2e-3)
    assert value(desired_delay, 5) == pytest.approx(value(desired_delay, 6), abs=0.01)
    desired_peak = rows(table_52, '| joint1 | desired | peak_time |')[0]
    assert value(desired_peak, 4) == pytest.approx(0.5, abs=2e-3)
    link2_delay = rows(table_52, '| joint2 | desired | delay_time |')[0]
    assert value(link2_delay, 5) == pytest.approx(0.2018, abs=0.01)  # the thesis's value
    study = report.split('## Chattering study')[1]
    sign = rows(study, '| sign |')[0]
    layer = rows(study, '| layer_0.05 |')[0]
    assert value(sign, 4) > 50 * value(layer, 4)  # chattering index u0


def test_existing_output_is_refused(reproduced, capsys):
    assert main(['reproduce', '--out', str(reproduced), '--duration', '0.1']) == 2
    assert 'exists already' in capsys.readouterr().err
