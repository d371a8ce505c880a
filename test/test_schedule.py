"""An offline run with a recorded run's swaps and gain changes (loop.single.simulate_schedule)."""

import numpy as np
from smc_control import config
from smc_control.bag.reader import read_run
from smc_control.bag.writer import write_result
from smc_control.loop import single


def test_no_events_is_the_plain_run():
    run = config.build('arm', 'smc', overrides={'duration': 0.5})
    plain, scheduled = single.simulate(run), single.simulate_schedule(run, [])
    np.testing.assert_allclose(scheduled.state, plain.state, rtol=0, atol=1e-12)
    assert [(s[0], s[1]) for s in scheduled.segments] == [(0, 'smc')]


def test_swaps_and_gains_land_on_their_steps_and_the_bag_records_each_stretch(tmp_path):
    run = config.build('arm', 'smc', overrides={'duration': 1.0})
    schedule = [(300, 'rbf_smc', {}), (500, 'rbf_smc', {'smc': {'k': [1.0, 1.0]}}),
                (700, 'smc', {}), (800, 'smc', {'smc': {'lambda': [20.0, 20.0]}})]
    result = single.simulate_schedule(run, schedule)
    assert [(s[0], s[1]) for s in result.segments] == [(0, 'smc'), (300, 'rbf_smc'),
                                                       (700, 'smc')]
    # before the first event: the plain run; smc comes back with the gain set while it was out
    plain = single.simulate(run, duration=0.3)
    np.testing.assert_allclose(result.state[:300], plain.state, rtol=0, atol=1e-12)
    # the gain set on smc while it was out is the one it comes back with
    changed = single.simulate_schedule(run, schedule[:1] + schedule[2:])
    assert not np.array_equal(changed.effort[700:], result.effort[700:])
    np.testing.assert_array_equal(changed.effort[:700], result.effort[:700])
    write_result(result, tmp_path / 'bag')
    recorded = read_run(str(tmp_path / 'bag'))
    assert recorded.switches == [(0.0, 'smc'), (0.3, 'rbf_smc'), (0.7, 'smc')]
    smc, rbf = recorded.commands['smc'], recorded.commands['rbf_smc']
    assert smc.time.size == 600 and rbf.time.size == 400
    assert not ((smc.time >= 0.3) & (smc.time < 0.7)).any()
    np.testing.assert_array_equal(recorded.effort, result.effort)
    assert recorded.states['rbf_smc'].values.shape == (400, len(result.segments[1][2]))
