"""The batched simulator, gain tuning and Monte Carlo robustness."""

import numpy as np
import pytest
from smc_control import config
from smc_control.cli import main
from smc_control.loop import single
from smc_control.loop.batch import member_config, simulate_batch
from smc_control.studies.robustness import sample_plants, study
from smc_control.studies.tune import tune
import yaml

CASES = [
    ('arm', 'smc', [{'m1': 1.0}, {'m1': 1.3, 'l2': 0.9}, {'m2': 0.8}],
     [{'k': [5, 5]}, {'k': [2, 3], 'boundary_layer': 0.1}, {'lambda': [4, 4]}]),
    ('arm', 'rbf_smc', [{'friction_coeff': 0.02}, {'friction_coeff': 0.05}],
     [{'gamma': 100.0}, {'gamma': 50.0, 'kv': [30, 40]}]),
    ('arm', 'computed_torque', [{'m1': 0.9}, {}], [{'kp': [10, 20]}, {}]),
    ('arm', 'backstepping', [{'l1': 1.1}, {}], [{'eta': [0.5, 0.5]}, {'c1': [2, 3]}]),
    ('pendulum', 'smc', [{'m': 0.1}, {'m': 0.12}], [{'eta': 0.2}, {'eta': 1.0, 'c1': 20.0}]),
    ('pendulum', 'rbf_smc', [{'m': 0.1}, {'l': 0.45}], [{'k1': 35.0}, {'gamma1': 100.0}]),
    ('cartpole', 'smc', [{'M': 1.2}, {}], [{'k': 3.0}, {'eta': 0.2}]),
    ('cartpole', 'rbf_smc', [{'M': 1.0}, {'b': 0.2}], [{'k': 5.0}, {'gamma': 5.0}]),
]


@pytest.mark.parametrize('system, controller, plants, gains', CASES)
def test_batch_members_equal_single_runs(system, controller, plants, gains):
    cfg = config.build(system, controller)
    batch = simulate_batch(cfg, plants, gains, duration=1.0, record=True)
    for k, (plant, gain) in enumerate(zip(plants, gains)):
        alone = single.simulate(member_config(cfg, plant, gain), duration=1.0)
        assert np.abs(alone.state - batch.state[:, k]).max() < 1e-12
        assert np.abs(alone.effort - batch.effort[:, k]).max() < 1e-9
    # the members really differ
    assert np.abs(batch.state[:, 0] - batch.state[:, 1]).max() > 1e-6


def test_batch_structural_settings_must_agree():
    cfg = config.build('arm', 'rbf_smc')
    with pytest.raises(ValueError, match='cannot vary'):
        simulate_batch(cfg, gains=[{'n_nodes': 4}, {'n_nodes': 8}], duration=0.01)
    with pytest.raises(ValueError, match='same for the whole batch'):
        simulate_batch(cfg, plants=[{'friction': True}, {'friction': False}], duration=0.01)


@pytest.mark.parametrize('values, message', [
    ([1.0, float('nan'), -1.0], 'm1 must be finite, got nan'),  # the first bad member's
    ([1.0, 2.0, -1.0], 'm1 must be >= 1e-06, got -1'),
    ([1.0, float('inf')], 'm1 must be finite, got inf'),
    ([1.0, True], 'm1 must be a number, got True'),
    ([1.0, 'heavy'], "m1 must be a number, got 'heavy'")])
def test_batch_overrides_are_validated_member_by_member(values, message):
    # a batch checks a float override's members at once: a bad one still gets its own message
    cfg = config.build('arm', 'smc')
    with pytest.raises(ValueError) as error:
        simulate_batch(cfg, plants=[{'m1': value} for value in values], duration=0.01)
    assert str(error.value) == message
    good = simulate_batch(cfg, plants=[{'m1': value} for value in (0.5, 1.0, 2.0)], duration=0.01)
    assert not good.diverged.any()


def test_tuning_improves_a_poor_start_within_a_small_budget():
    cfg = config.build('arm', 'computed_torque', overrides={
        'computed_torque.kp': [4.0, 4.0], 'computed_torque.kd': [2.0, 2.0]})
    result = tune(cfg, budget=80, duration=1.0)
    assert result['before'] == pytest.approx(1.2)  # 1 + w_chattering + w_peak at the start
    assert result['after'] < 0.95 * result['before']
    assert result['evaluations'] <= 80 + 20  # the budget, give or take a generation
    tuned = config.build('arm', 'computed_torque', overrides={
        f'computed_torque.{k}': list(v) for k, v in result['gains'].items()})
    poor = single.simulate(cfg, duration=1.0)
    better = single.simulate(tuned, duration=1.0)
    error = (lambda r: np.abs(r.ref_position - r.position()).mean())
    assert error(better) < error(poor)


def test_tune_cli_writes_loadable_params(tmp_path, capsys):
    out = tmp_path / 'tuned.yaml'
    code = main(['tune', '--system', 'pendulum', '--controller', 'smc', '--duration', '0.5',
                 '--budget', '30', '--samples', '2', '--set', 'smc.c1=2', '--out', str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert 'objective before' in text and 'after' in text
    document = yaml.safe_load(out.read_text())
    assert set(document['smc']['ros__parameters']) == {'c1', 'c2', 'eta'}
    loaded = config.build('pendulum', 'smc', params_files=[str(out)])
    assert loaded.controllers['smc']['c1'] == document['smc']['ros__parameters']['c1']


def test_robustness_of_a_stable_tuning_has_no_divergence():
    cfg = config.build('arm', 'smc', overrides={'smc.switching': 'saturation'})
    summary = study(cfg, samples=50, spread=0.2, duration=2.0)
    assert summary['diverged_fraction'] == 0.0
    stats = summary['metrics']['joint1 RMSE']
    assert stats['max'] < 0.5
    # the table is the batch's own per-member numbers, and the spread makes them differ
    rmse = summary['result'].rmse[:, 0]
    assert stats['p95'] == pytest.approx(np.percentile(rmse, 95), rel=1e-12)
    assert stats['max'] == pytest.approx(rmse.max(), rel=1e-12)
    assert stats['p95'] > 1.01 * stats['p5']
    # the controller's model is the unperturbed plant: on it, it tracks best
    nominal = simulate_batch(cfg, plants=[{}], duration=2.0, metrics_from=1.0).rmse[0, 0]
    assert nominal < rmse.min()


def test_robustness_flags_an_unstable_one():
    cfg = config.build('pendulum', 'none')
    summary = study(cfg, samples=20, spread=0.2, duration=3.0)
    assert summary['diverged_fraction'] == 1.0


def test_samples_are_within_the_spread_and_reproducible():
    cfg = config.build('arm', 'smc', overrides={'plant.model': 'p_vector'})
    plants = sample_plants(cfg, 100, 0.2, seed=3)
    assert plants == sample_plants(cfg, 100, 0.2, seed=3)
    ratios = np.array([np.array(p['p']) / np.array(cfg.plant['p']) for p in plants])
    assert ratios.min() >= 0.8 and ratios.max() <= 1.2 and ratios.std() > 0.05


def test_robustness_cli_table_and_plots(tmp_path, capsys):
    code = main(['robustness', '--system', 'pendulum', '--controller', 'smc', '--samples', '30',
                 '--duration', '1', '--plots', str(tmp_path / 'plots'), '--json',
                 str(tmp_path / 'r.json')])
    assert code == 0
    out = capsys.readouterr().out
    assert 'diverged: 0.0 %' in out and 'pole RMSE' in out and 'worst case' in out
    assert (tmp_path / 'plots' / 'robustness_histograms.png').is_file()
    assert (tmp_path / 'plots' / 'robustness_envelope.png').is_file()


def test_batch_metrics_are_the_analysis_definitions():
    """A member's RMSE, ITAE and chattering equal analyze's for the same run and window."""
    from smc_control.analysis import metrics
    cfg = config.build('arm', 'smc', overrides={'smc.switching': 'saturation'})
    plants = [{}, {'m2': 1.3}]
    batch = simulate_batch(cfg, plants=plants, duration=2.0, metrics_from=1.0)
    for k, plant in enumerate(plants):
        alone = single.simulate(member_config(cfg, plant, {}), duration=2.0)
        window = alone.time >= 1.0
        time, error = alone.time[window], (alone.ref_position - alone.position())[window]
        for j in range(2):
            assert batch.rmse[k, j] == pytest.approx(metrics.rmse(error[:, j], time), rel=1e-12)
            assert batch.itae[k, j] == pytest.approx(metrics.itae(error[:, j], time), rel=1e-12)
            assert batch.chattering[k, j] == pytest.approx(metrics.total_variation_rate(
                alone.effort[window, j], time), rel=1e-12)
