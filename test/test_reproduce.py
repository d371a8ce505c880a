"""``smc_control reproduce`` on a shortened horizon (long enough for one period of sin t)."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from smc_control.cli import main
from smc_control.studies.reproduce import SCENARIOS, STUDY


@pytest.fixture(scope='module')
def reproduced(tmp_path_factory):
    """Reproduce as a user does: a fresh process (a test process may hold rclpy's threads)."""
    out = tmp_path_factory.mktemp('reproduce') / 'out'
    command = os.path.join(os.path.dirname(sys.executable), 'smc_control')
    done = subprocess.run([command, 'reproduce', '--out', str(out), '--jobs', '2',
                           '--duration', '3.5'], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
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
    for name in ('liu_chap6_1', 'liu_chap9_7'):
        section = report.split(f'### {name}:')[1].split('###')[0]
        assert 'Source: J. Liu, MATLAB example' in section
        assert '| u0 |' in section


def rows(report, prefix):
    return [line for line in report.splitlines() if line.startswith(prefix)]


def value(row, column):
    """Return a cell's number: NaN for a dash (and its footnote), without "(trough)"."""
    cell = row.split('|')[column].strip()
    return math.nan if cell.startswith('-') and not cell[1:2].isdigit() else float(
        cell.removesuffix(' (trough)'))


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
    implicit = rows(study, '| implicit |')[0]
    assert value(sign, 4) > 100 * value(implicit, 4)  # the same gains, no layer to tune


def test_smc_and_rbf_smc_are_compared_on_one_plant_and_the_opposite_is_said(reproduced):
    report = (reproduced / 'REPORT.md').read_text()
    section = report.split('## Comparisons the thesis draws')[1].split('With and without')[0]
    assert "on one plant: Liu's arm with friction and disturbance" in section
    overshoot = rows(section, '| joint1 overshoot % |')[0]
    smc, rbf = value(overshoot, 2), value(overshoot, 3)
    assert (value(overshoot, 4), value(overshoot, 5)) == (17.9, 14.18)  # Tables 5.2, 5.4
    assert rbf > smc and 'no, the opposite: RBF-SMC higher here' in overshoot
    # the SMC column is the chattering study's sign run (the same plant as RBF-SMC's), as
    # its bag says
    from smc_control.analysis import metrics
    from smc_control.bag.reader import read_run
    run = read_run(str(reproduced / 'bags' / 'chattering_sign'))
    plants = [read_run(str(reproduced / 'bags' / name)).run_config['params']['/**'][
        'ros__parameters']['plant'] for name in ('chattering_sign', 'arm_rbf_smc')]
    assert plants[0] == plants[1] and plants[0]['model'] == 'p_vector'
    chattering = metrics.total_variation_rate(run.effort[:, 0], run.time)
    assert value(rows(section, '| u0 chattering')[0], 2) == pytest.approx(chattering, rel=1e-3)
    assert 'not comparable' in rows(section, '| joint2 overshoot % |')[0]


def test_implicit_switching_on_chap6_1_removes_the_chattering_of_sign(reproduced):
    report = (reproduced / 'REPORT.md').read_text()

    def u0_chattering(name):
        section = report.split(f'### {name}:')[1].split('###')[0]
        return value(rows(section, '| u0 |')[0], 4)
    assert u0_chattering('liu_chap6_1') > 100 * u0_chattering('liu_chap6_1_implicit')


def test_chap6_1_gives_the_continuous_loops_figures_beside_the_sampled_ones(reproduced):
    report = (reproduced / 'REPORT.md').read_text()
    section = report.split('### liu_chap6_1:')[1].split('###')[0]
    sampled = rows(section, '| sampled, 1000 Hz |')[0]
    continuous = rows(section, '| continuous, 0.1 ms RK4 |')[0]
    # the figures of issue 26, measured by an independent re-implementation of chap6_1 run
    # with the law at every RK4 stage of 0.1 ms (1.31e-5 rad) and at the 1 kHz hold
    # (2.67e-4 rad); its chattering (744 and 6,509 N/s) is over the second half of 10 s,
    # where this shortened reproduction has 3.5 s
    assert value(continuous, 2) == pytest.approx(1.31e-5, rel=0.01)
    assert value(sampled, 2) == pytest.approx(2.67e-4, rel=0.01)
    assert value(sampled, 4) > 5 * value(continuous, 4)
    # the sampled row is the bag's own: its max |e| is the one the tracking table gives
    assert value(sampled, 2) == value(rows(section, '| pole |')[0], 4)


def test_the_report_says_the_chap6_1_disturbance_is_assumed(reproduced):
    report = (reproduced / 'REPORT.md').read_text()
    section = report.split('### liu_chap6_1:')[1].split('###')[0]
    assert "assumed: Liu's plant file for chap6_1 was not found" in section
    assert 'disturbance 10 sin t' in section


def test_implicit_tde_on_chap6_1_meets_the_continuous_loops_accuracy_without_chattering(
        reproduced):
    # issue 26's goal at 1 kHz, same gains: 100x less chattering than sign, and max |e| after
    # 1 s within 2x the continuous loop's (the implicit law alone, at about 2.7e-4, is held
    # off the surface by h times the disturbance)
    report = (reproduced / 'REPORT.md').read_text()

    def figures(name):
        section = report.split(f'### {name}:')[1].split('###')[0]
        return value(rows(section, '| pole |')[0], 4), value(rows(section, '| u0 |')[0], 4)
    tde_error, tde_chattering = figures('liu_chap6_1_implicit_tde')
    _, sign_chattering = figures('liu_chap6_1')
    implicit_error, _ = figures('liu_chap6_1_implicit')
    continuous = report.split('### liu_chap6_1:')[1].split('###')[0]
    continuous_error = value(rows(continuous, '| continuous, 0.1 ms RK4 |')[0], 2)
    assert sign_chattering > 100 * tde_chattering
    assert tde_error <= 2 * continuous_error and tde_error < implicit_error / 10


def test_existing_output_is_refused(reproduced, capsys):
    assert main(['reproduce', '--out', str(reproduced), '--duration', '0.1']) == 2
    assert 'exists already' in capsys.readouterr().err


def test_pendulum_tables_are_on_the_angle_and_its_rate(reproduced):
    """Tables 5.6 and 5.7 on x1 and x2, against an independent reading of the bags."""
    from smc_control.analysis import metrics
    from smc_control.bag.reader import read_run
    report = (reproduced / 'REPORT.md').read_text()
    for table, period, bag in (('5.6', 2.0, 'pendulum_smc'),
                               ('5.7', 2 * math.pi, 'pendulum_rbf_smc')):
        text = report.split(f'## Table {table}: pendulum angle x1 and rate x2')[1]
        text = text.split('## ')[0]
        # 0.1 sin(w t) peaks a quarter period in, x2's reference 0.1 w cos(w t) at half
        assert value(rows(text, '| x1 desired | peak_time |')[0], 3) == pytest.approx(
            period / 4, abs=2e-3)
        trough = rows(text, '| x2 desired | peak_time |')[0]
        assert value(trough, 3) == pytest.approx(period / 2, abs=2e-3)
        assert '(trough)' in trough  # the cosine falls to it
        run = read_run(str(reproduced / 'bags' / bag))
        band = 0.02 * np.max(np.abs(run.ref_position[:, 0]))
        settling = metrics.settling_time(run.error[:, 0], run.time, band)
        assert value(rows(text, '| x1 actual | settling_time |')[0], 3) == pytest.approx(
            settling, abs=1e-3)
        assert settling < 1.0  # the thesis's 5.8 s and 5.46 s fit neither reference
        assert value(rows(text, '| x1 actual | peak_time |')[0], 5) in (2.0, 2.09)
        # the pendulum starts 3 degrees off its reference: no step figure holds for it
        assert value(rows(text, '| x1 actual | overshoot_pct |')[0], 3) != value(
            rows(text, '| x1 actual | overshoot_pct |')[0], 3)
        assert 'not where the reference starts (0)' in text
        # its sinusoid figures instead, against the bag read independently
        ratio, lag, rmse = (value(rows(text, '| pole | position |')[0], c) for c in (3, 4, 5))
        after = run.time >= 1.0
        error = run.ref_position[after, 0] - run.position[after, 0]
        assert rmse == pytest.approx(float(np.sqrt(np.mean(error ** 2))), rel=1e-3)
        swing = np.ptp(run.position[after, 0]) / np.ptp(run.ref_position[after, 0])
        assert ratio == pytest.approx(swing, abs=0.02) and abs(lag) < 1.0
    assert '### Extra to Table 5.6: the cart of the full cart-pole' in report


def test_arm_tables_give_the_variant_with_link_2_on_its_reference(reproduced):
    report = (reproduced / 'REPORT.md').read_text()
    table_52 = report.split('## Table 5.2')[1].split('## Table')[0]
    overshoot = rows(table_52, '| joint2 | actual | overshoot_pct |')[0]
    # from rest at q = 0 link 2 starts 1 rad off cos(0) = 1: its step figures do not hold
    assert math.isnan(value(overshoot, 4)) and overshoot.split('|')[4].strip() == '- (1)'
    assert '- (1) starts at 0, not where the reference starts (1)' in table_52
    assert value(overshoot, 7) < 1.0  # from [0, 1, 0, 0] it starts on cos(0) = 1
    assert value(overshoot, 6) == pytest.approx(14.53)
