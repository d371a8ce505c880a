"""RBF-SMC weights saved at the end of a run and loaded at the start of another."""

import numpy as np
import pytest
from smc_control.cli import main
from smc_control.config import build
from smc_control.controllers import rbf_network
from smc_control.controllers.arm_rbf_smc import ideal_output
from smc_control.loop.single import simulate
from smc_control.outputs import OutputError
from smc_control.systems import ARM
from smc_control.trajectories import ReferencePoint

LIU_ARM = {f'plant.{k}': v for k, v in ARM.scenarios['rbf_smc']['plant'].items()}


def trained(tmp_path, seconds=1.0, **overrides):
    """Return the weights file of a run of ``seconds`` and the run's config, saving nothing."""
    path = str(tmp_path / 'w.npz')
    simulate(build('arm', 'rbf_smc', overrides=dict(
        LIU_ARM, **{'rbf_smc.save_weights': path}, **overrides)), duration=seconds)
    return path, build('arm', 'rbf_smc', overrides=dict(LIU_ARM, **overrides))


def test_saved_weights_load_into_the_same_network(tmp_path):
    path, config = trained(tmp_path)
    learned = config.build_controller()
    with np.load(path) as data:
        saved = data['weights']
    assert saved.shape == learned.network.shape and np.abs(saved).max() > 0.1
    warm = build('arm', 'rbf_smc', overrides=dict(
        LIU_ARM, **{'rbf_smc.weights_file': path})).build_controller()
    np.testing.assert_array_equal(warm.network.weights, saved)
    # the warm controller's first command is the cold one's with the saved weights put in
    cold = build('arm', 'rbf_smc', overrides=LIU_ARM).build_controller()
    cold.network.weights = saved.copy()
    x = np.array([0.1, 0.9, 3.0, -0.2])
    reference = config.trajectory()(0.25)
    np.testing.assert_array_equal(warm.update(0.25, x, reference)[0],
                                  cold.update(0.25, x, reference)[0])


def test_an_existing_weights_file_is_never_overwritten(tmp_path):
    path = tmp_path / 'w.npz'
    path.write_bytes(b'keep me')
    with pytest.raises(OutputError, match='exists already'):
        build('arm', 'rbf_smc', overrides={'rbf_smc.save_weights': str(path)}
              ).build_controller()
    assert path.read_bytes() == b'keep me'


@pytest.mark.parametrize('change, reason', [
    ({'rbf_smc.n_nodes': 8}, 'saved for another network'),
    ({'rbf_smc.network': 'per_joint'}, 'saved for another network'),
    ({'rbf_smc.error_rate_scale': 4.0}, 'saved for another network'),
])
def test_weights_of_another_layout_are_refused(tmp_path, change, reason):
    path, _ = trained(tmp_path, seconds=0.01)
    with pytest.raises(OutputError, match=reason):
        build('arm', 'rbf_smc', overrides=dict(
            LIU_ARM, **{'rbf_smc.weights_file': path}, **change)).build_controller()


@pytest.mark.parametrize('content, reason', [
    (b'', 'not a weights file'),
    (b'PK\x03\x04 not really a zip', 'not a weights file'),
    (None, 'No such file'),
])
def test_unreadable_weights_files_are_refused_in_one_line(tmp_path, content, reason, capsys):
    path = tmp_path / 'w.npz'
    if content is not None:
        path.write_bytes(content)
    code = main(['simulate', '--system', 'arm', '--controller', 'rbf_smc', '--duration', '0.01',
                 '--set', f'rbf_smc.weights_file={path}'])
    err = capsys.readouterr().err.strip()
    assert code == 2 and reason in err and len(err.splitlines()) == 1


def test_non_finite_and_misshapen_weights_are_refused(tmp_path):
    path, config = trained(tmp_path, seconds=0.01)
    network = config.build_controller().network
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    for name, value, reason in (('weights', np.full(network.shape, np.nan), 'non-finite'),
                                ('weights', np.zeros((3, 2)), 'shape')):
        bad = tmp_path / f'{reason}.npz'
        np.savez(bad, **dict(arrays, **{name: value}))
        with pytest.raises(OutputError, match=reason):
            rbf_network.load(str(bad), network, scale=config.build_controller().scale)


def test_a_batch_cannot_save_weights(tmp_path):
    from smc_control.loop.batch import simulate_batch
    config = build('arm', 'rbf_smc', overrides={'rbf_smc.save_weights': str(tmp_path / 'w')})
    with pytest.raises(ValueError, match='single run'):
        simulate_batch(config, plants=[{}, {}], duration=0.01)
    assert not (tmp_path / 'w').exists()


def test_a_warm_network_starts_near_the_function_it_learned(tmp_path):
    """At the demo's swap the warm network's f_hat is close to f; a cold one's is zero."""
    path, config = trained(tmp_path, seconds=20.0)
    smc_run = simulate(build('arm', 'smc', overrides=LIU_ARM), duration=5.0)
    x, t = smc_run.state[-1], smc_run.time[-1]
    reference = config.trajectory()(t)
    model = ARM.build_model(config.plant)
    f = ideal_output(model, x, reference, np.array([5.0, 5.0]))
    for weights_file, most in ((path, 0.25), ('', None)):
        controller = build('arm', 'rbf_smc', overrides=dict(
            LIU_ARM, **{'rbf_smc.weights_file': weights_file})).build_controller()
        _, internals = controller.update(t, x, ReferencePoint(*reference))
        f_hat = np.array([internals['f_hat1'], internals['f_hat2']])
        relative = np.linalg.norm(f_hat - f) / np.linalg.norm(f)
        if most is None:
            assert relative == pytest.approx(1.0)  # cold: f_hat = 0
        else:
            assert relative < most


def test_a_weights_member_that_inflates_beyond_its_shape_is_refused_unread(tmp_path, monkeypatch):
    import zipfile
    path, config = trained(tmp_path, seconds=0.01)
    network, scale = config.build_controller().network, config.build_controller().scale
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    # members the loader does not use are never opened, however large they inflate
    padded = tmp_path / 'padded.npz'
    np.savez_compressed(padded, junk=np.zeros(20_000_000), **arrays)  # 160 MB, 150 kB on disk
    opened = []
    real_open = zipfile.ZipFile.open
    monkeypatch.setattr(zipfile.ZipFile, 'open', lambda self, name, *a, **k: (
        opened.append(getattr(name, 'filename', name)), real_open(self, name, *a, **k))[1])
    np.testing.assert_array_equal(rbf_network.load(str(padded), network, scale=scale),
                                  arrays['weights'])
    assert 'junk.npy' not in opened and 'weights.npy' in opened
    # a member that declares more bytes than its values can take is refused before inflating
    bomb = tmp_path / 'bomb.npz'
    np.savez_compressed(bomb, **dict(arrays, weights=np.zeros((4000, 4000))))
    opened.clear()
    with pytest.raises(OutputError, match='member weights declares 128000128 bytes'):
        rbf_network.load(str(bomb), network, scale=scale)
    assert 'weights.npy' not in opened


def test_a_weights_target_that_appears_during_the_run_keeps_the_run(tmp_path, capsys):
    target = tmp_path / 'w.npz'
    config = build('arm', 'rbf_smc', overrides=dict(LIU_ARM, **{
        'rbf_smc.save_weights': str(target)}))

    def appear(fraction):
        if fraction >= 0.5 and not target.exists():
            target.write_bytes(b'not ours')
    result = simulate(config, duration=0.2, progress=appear)
    assert len(result.time) == 200  # the run is kept: its bag can be written
    assert target.read_bytes() == b'not ours'
    moved = tmp_path / 'w-1.npz'
    assert moved.is_file() and 'the learned weights are in' in capsys.readouterr().err
    with np.load(moved) as data:
        assert data['weights'].shape == build('arm', 'rbf_smc', overrides=LIU_ARM
                                              ).build_controller().network.shape
