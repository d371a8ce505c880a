"""The main job: SMC with sign switching, then a warm RBF-SMC, over real DDS."""

import subprocess
import sys

import numpy as np
import pytest
from ros_helpers import new_domain, ros_env
from smc_control.analysis.swap import swap_verdict, verdict_lines
from smc_control.bag.reader import read_run
from smc_control.config import build
from smc_control.controllers import rbf_network
from smc_control.controllers.arm_rbf_smc import ideal_output
from smc_control.demo import demo_document, RBF_GAINS
from smc_control.systems import ARM
from smc_control.trajectories import ReferencePoint

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    cwd = tmp_path_factory.mktemp('demo')
    done = subprocess.run([sys.executable, '-m', 'smc_control.demo'], cwd=cwd,
                          env=ros_env(new_domain()), capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (directory,) = (cwd / 'runs').iterdir()
    return directory, done.stdout


def test_demo_writes_its_run_next_to_its_bag(demo):
    directory, stdout = demo
    for name in ('params.yaml', 'rbf_smc_weights.npz', 'rbf_smc_weights_after.npz',
                 'verdict.txt', 'bag/metadata.yaml', 'animation.gif',
                 'figures/position_joint1.png', 'figures/position_joint2.png',
                 'figures/effort_u0.png', 'figures/effort_u1.png'):
        assert (directory / name).is_file(), name
    from PIL import Image
    with Image.open(directory / 'animation.gif') as gif:  # 10 s at 10 frames a second
        assert gif.n_frames == 100
    verdict = (directory / 'verdict.txt').read_text().splitlines()
    assert len(verdict) == 3 and verdict[0].startswith('smc -> rbf_smc at t = ')
    # the swap stated in the parameters lands on its step
    assert verdict[0].startswith('smc -> rbf_smc at t = 5.000 s')
    assert '\n'.join(verdict) in stdout


def test_verdict_chattering_falls_and_the_arm_still_tracks(demo):
    directory, _ = demo
    run = read_run(str(directory / 'bag'))
    assert [name for _, name in run.switches] == ['smc', 'rbf_smc']
    verdict = swap_verdict(run)
    assert (directory / 'verdict.txt').read_text().splitlines() == verdict_lines(
        verdict, run.joint_names)
    assert min(verdict['chattering_ratio']) > 10.0
    # after a second of transition the network tracks no worse than sign switching did
    assert max(verdict['rmse_ratio']) <= 1.0
    assert max(verdict['before']['rmse']) < 1e-4


def test_the_swapped_in_network_starts_warm(demo):
    directory, _ = demo
    run = read_run(str(directory / 'bag'))
    t_switch = run.switches[1][0]
    config = build('arm', 'rbf_smc', documents=[demo_document(10.0, 'b', 'w')],
                   overrides={'rbf_smc.weights_file': ''})
    assert config.controllers['rbf_smc']['kv'] == tuple(RBF_GAINS['kv'])
    internals = run.states['rbf_smc']
    k = int(np.searchsorted(internals.time, t_switch))
    i = int(np.searchsorted(run.time, internals.time[k]))
    x = np.concatenate((run.position[i], run.velocity[i]))
    reference = ReferencePoint(run.ref_position[i], run.ref_velocity[i],
                               run.ref_acceleration[i])
    f = ideal_output(ARM.build_model(config.plant), x, reference, RBF_GAINS['lambda'])
    f_hat = np.array([internals.column('f_hat1')[k], internals.column('f_hat2')[k]])
    # a cold network would start at f_hat = 0, a relative error of 1
    assert np.linalg.norm(f_hat - f) / np.linalg.norm(f) < 0.25


def test_the_node_saves_what_it_learned_at_shutdown(demo):
    directory, _ = demo
    controller = build('arm', 'rbf_smc', documents=[demo_document(10.0, 'b', 'w')],
                       overrides={'rbf_smc.weights_file': ''}).build_controller()
    before, after = (rbf_network.load(str(directory / name), controller.network,
                                      scale=controller.scale)
                     for name in ('rbf_smc_weights.npz', 'rbf_smc_weights_after.npz'))
    # it went on learning in the 5 s it drove the arm, from where the offline run left off
    assert 0 < np.abs(after - before).max() < 0.5 * np.abs(before).max()
