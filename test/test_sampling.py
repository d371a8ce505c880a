"""``smc_control sampling``: each switching law's accuracy against the control period."""

import json

import pytest
from smc_control.cli import main
from smc_control.studies import sampling

PERIODS = (4e-3, 2e-3, 1e-3, 5e-4)


@pytest.fixture(scope='module')
def summary():
    return sampling.study(('sign', 'super_twisting', 'implicit', 'implicit_tde'), PERIODS,
                          duration=3.0)


def test_fitted_slopes_are_those_theory_predicts(summary):
    laws = summary['laws']
    # first-order sliding: |s| = O(dt); super-twisting (Levant): O(dt^2)
    assert laws['sign']['slope_s'] == pytest.approx(1.0, abs=0.25)
    assert laws['super_twisting']['slope_s'] == pytest.approx(2.0, abs=0.25)
    assert laws['sign']['slope_e'] == pytest.approx(1.0, abs=0.25)


def test_the_implicit_law_stays_far_closer_to_the_surface_than_sign(summary):
    sign, implicit = summary['laws']['sign'], summary['laws']['implicit']
    for k, period in enumerate(PERIODS):
        assert implicit['s'][k] < sign['s'][k] / 10.0, period  # O(dt^2) against O(dt)
        assert implicit['e'][k] < sign['e'][k], period


def test_implicit_tde_stays_closer_to_the_surface_than_implicit_at_every_period(summary):
    implicit, tde = summary['laws']['implicit'], summary['laws']['implicit_tde']
    for k, period in enumerate(PERIODS):
        assert tde['s'][k] < implicit['s'][k] / 10.0, period
        assert tde['e'][k] <= implicit['e'][k] * 1.05, period  # both reach a floor of e
    assert implicit['slope_s'] == pytest.approx(2.0, abs=0.25)
    assert tde['slope_s'] > 1.75  # O(dt^2) at least


def test_the_command_writes_the_table_json_and_plot(tmp_path, capsys):
    out, plots = tmp_path / 'sampling.json', tmp_path / 'plots'
    assert main(['sampling', '--periods', '2e-3', '1e-3', '--laws', 'sign', 'implicit',
                 '--duration', '1', '--json', str(out), '--plots', str(plots)]) == 0
    table = capsys.readouterr().out
    assert 'implicit' in table and 'slope' in table
    written = json.loads(out.read_text())
    assert written['periods'] == [2e-3, 1e-3] and set(written['laws']) == {'sign', 'implicit'}
    assert (plots / 'sampling.png').stat().st_size > 10_000


@pytest.mark.parametrize('argv, message', [
    (['--periods', '1e-3'], 'at least two'),
    (['--periods', 'nan', '1e-3'], 'not a finite number'),
    (['--periods', '0', '1e-3'], 'outside'),
    (['--periods', '1e-3', '1e-3'], 'repeats'),
    (['--laws', 'sign', 'bogus'], '--laws takes'),
    (['--duration', 'inf'], 'argument --duration: inf is not a finite number'),
])
def test_bad_input_is_refused_in_one_line(argv, message, capsys):
    assert main(['sampling'] + argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
