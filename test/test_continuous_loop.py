"""The continuous loop: the law evaluated at every RK4 stage, the limit of the sampled loop."""

import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from smc_control import config
from smc_control.loop import single


def closed_loop_ode(cfg):
    """Return the closed loop as one ODE, the law inside it (as Liu's ode45 examples run)."""
    model = cfg.system.build_model(cfg.simulated_plant())
    controller = cfg.build_controller()
    trajectory = cfg.trajectory()
    limit = cfg.run['effort_limit']

    def rate(t, x):
        u, _ = controller.update(t, x, trajectory(t))
        return model.derivative(t, x, np.clip(u, -limit, limit))
    return rate


@pytest.mark.parametrize('system, controller, overrides', [
    # smooth closed loops (tanh, a wide layer), where RK4 keeps its order
    ('pendulum', 'smc', {'smc.switching': 'tanh', 'smc.boundary_layer': 0.5,
                         'plant.disturbance': True}),
    ('arm', 'smc', {'smc.switching': 'tanh', 'smc.boundary_layer': 0.5, 'effort_limit': 1e4,
                    'rate': 100.0}),
])
def test_the_continuous_loop_is_rk4_on_the_closed_loop_ode(system, controller, overrides):
    errors = {}
    for substeps in (2, 4):
        cfg = config.build(system, controller, overrides=dict(overrides, substeps=substeps))
        continuous = single.simulate(cfg, duration=1.0, continuous=True)
        solved = solve_ivp(closed_loop_ode(cfg), (0.0, continuous.time[-1]),
                           np.array(cfg.run['initial_state'], dtype=float), method='DOP853',
                           t_eval=continuous.time, rtol=1e-12, atol=1e-13)
        errors[substeps] = np.max(np.abs(continuous.state - solved.y.T))
    sampled_error = np.max(np.abs(single.simulate(cfg, duration=1.0).state - solved.y.T))
    # fourth order: half the step, a sixteenth of the error (a law or reference taken at
    # the wrong instant of a stage would leave first or second order)
    assert errors[2] / errors[4] > 10
    assert sampled_error > 1e3 * errors[4]  # the held law is O(dt) off the ODE


def test_the_continuous_loop_removes_most_of_sign_chattering_on_chap6_1():
    from smc_control.analysis import metrics
    from smc_control.studies.reproduce import LIU_CHAP6_1
    cfg = config.build('pendulum', 'smc', overrides=dict(LIU_CHAP6_1.overrides, substeps=10))
    runs = [single.simulate(cfg, duration=2.0, continuous=continuous)
            for continuous in (False, True)]
    after = runs[0].time >= 1.0
    errors = [np.max(np.abs(r.ref_position[after, 0] - r.state[after, 0])) for r in runs]
    chattering = [metrics.total_variation_rate(r.effort[after, 0], r.time[after]) for r in runs]
    # the sampled sign law is held off the surface by about dt times the disturbance
    assert errors[1] < errors[0] / 10 and chattering[1] < chattering[0] / 5


@pytest.mark.parametrize('system, controller, overrides, kept', [
    ('arm', 'rbf_smc', {}, 'rbf_smc with switching sign'),
    ('arm', 'smc', {'smc.switching': 'super_twisting'}, 'switching super_twisting'),
    ('pendulum', 'smc', {'smc.switching': 'implicit'}, 'switching implicit'),
    ('pendulum', 'rbf_smc', {}, 'rbf_smc with switching none'),
])
def test_a_law_with_a_state_is_refused_in_one_line(system, controller, overrides, kept):
    cfg = config.build(system, controller, overrides=overrides)
    with pytest.raises(ValueError, match='keeps a state between periods') as error:
        single.simulate(cfg, duration=0.1, continuous=True)
    assert kept in str(error.value) and '\n' not in str(error.value)


def test_simulate_continuous_records_and_says_so(tmp_path, capsys):
    import json
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    import yaml
    from smc_control.bag.reader import read_run
    from smc_control.cli import main
    bag = tmp_path / 'continuous'
    argv = ['simulate', '--system', 'pendulum', '--set', 'plant.disturbance=true',
            '--duration', '0.5', '--quiet']
    assert main(argv + ['--continuous', '--bag', str(bag)]) == 0
    assert 'continuous loop (the law at every RK4 stage)' in capsys.readouterr().out
    # the bag holds what the continuous loop gives, and its /run_config says which loop
    cfg = config.build('pendulum', overrides={'plant.disturbance': True, 'duration': 0.5})
    expected = single.simulate(cfg, continuous=True)
    run = read_run(str(bag))
    assert np.array_equal(run.position, expected.position())
    assert run.run_config['loop'] == 'continuous'
    with open(next(bag.glob('*.mcap')), 'rb') as stream:  # as a standard decoder reads it
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        texts = [m.data for _, _, _, m in reader.iter_decoded_messages(topics=['/run_config'])]
    assert yaml.safe_load(texts[0])['loop'] == 'continuous'
    assert main(['analyze', str(bag), '--json', str(tmp_path / 'r.json')]) == 0
    assert 'continuous loop: the law evaluated at every RK4 stage' in capsys.readouterr().out
    assert json.loads((tmp_path / 'r.json').read_text())['evaluation'] == 'continuous'
    # a sampled run's bag says nothing of a loop, as before, and analyzes as sampled
    assert main(argv + ['--bag', str(tmp_path / 'sampled')]) == 0
    sampled = read_run(str(tmp_path / 'sampled'))
    assert 'loop' not in sampled.run_config
    assert not np.array_equal(sampled.position, run.position)
    assert main(['analyze', str(tmp_path / 'sampled'), '--json', str(tmp_path / 's.json')]) == 0
    assert json.loads((tmp_path / 's.json').read_text())['evaluation'] == 'sampled'
    assert main(['compare', str(tmp_path / 'sampled'), str(bag)]) == 0
    assert '| metric | sampled (smc) | continuous (smc, continuous) |' in capsys.readouterr().out


def test_simulate_continuous_refuses_a_law_with_a_state_in_one_line(tmp_path, capsys):
    from smc_control.cli import main
    bag = tmp_path / 'never'
    assert main(['simulate', '--controller', 'rbf_smc', '--duration', '0.1', '--continuous',
                 '--bag', str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'keeps a state between periods' in err[0]
    assert not os.path.exists(bag) and os.listdir(tmp_path) == []


def test_the_memory_check_counts_a_continuous_runs_reference(capsys):
    from smc_control.cli import main
    from smc_control.cli.preflight import check_affordable
    # 2,000 s at 1 kHz: its sampled arrays take about 0.3 GB; its reference at every half
    # RK4 step of 200 substeps, about 38 GB
    cfg = config.build('arm', 'smc', overrides={'duration': 2000.0, 'substeps': 200})
    check_affordable(cfg)
    with pytest.raises(ValueError, match='GiB of memory'):
        check_affordable(cfg, continuous=True)
    assert main(['simulate', '--duration', '2000', '--set', 'substeps=200', '--continuous',
                 '--quiet']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'GiB of memory' in err[0]
