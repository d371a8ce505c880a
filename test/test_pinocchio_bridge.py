"""The Pinocchio bridge: the compiled loop's ABA and RNEA are Pinocchio's, bit for bit."""

import os
import subprocess
import sys

import numpy as np
import pinocchio
import pytest
from smc_control.models import pinocchio_bridge, urdf_arm


@pytest.mark.parametrize('name, g, mass_scale', [
    ('thesis_arm', 9.8, 1.0), ('liu_arm', 9.81, 0.7), ('ur5e', 9.8, 1.2), ('cartpole', 9.8, 1.1)])
def test_the_bridge_gives_pinocchios_aba_and_rnea_bit_for_bit(name, g, mass_scale):
    model = urdf_arm.load(name).pinocchio_model(g, mass_scale)
    data = model.createData()
    arm = pinocchio_bridge.NativeArm(model)
    rng = np.random.default_rng(7)
    n = model.nv
    out = np.empty(n)
    for q, v, w in rng.normal(0.0, 2.0, (500, 3, n)):
        pinocchio_bridge.call(arm.aba, arm.handle, q, v, w, out)
        assert out.tolist() == pinocchio.aba(model, data, q, v, w).tolist()
        pinocchio_bridge.call(arm.rnea, arm.handle, q, v, w, out)
        assert out.tolist() == pinocchio.rnea(model, data, q, v, w).tolist()
    assert np.abs(out).max() > 1.0  # real torques, not zeros


def test_the_bridge_refuses_what_it_does_not_build():
    ball = pinocchio.Model()
    ball.addJoint(0, pinocchio.JointModelSpherical(), pinocchio.SE3.Identity(), 'ball')
    with pytest.raises(ValueError, match='builds no JointModelSpherical joint'):
        pinocchio_bridge.NativeArm(ball)
    n, kinds, *arrays = pinocchio_bridge.pack(urdf_arm.load('ur5e').pinocchio_model())
    kinds[2] = len(pinocchio_bridge.KINDS)  # a kind the C++ side does not know
    bridge = pinocchio_bridge.library()
    assert bridge.smc_arm_new(n, *(a.ctypes.data for a in [kinds] + arrays)) == 0


SCRIPT = """
import sys
import numpy as np
from smc_control import config
from smc_control.loop import compiled, single
cfg = config.build('urdf', 'smc', overrides={'plant.urdf': 'ur5e', 'plant.friction': True})
model = cfg.system.build_model(cfg.simulated_plant())
assert compiled.plan(model, cfg.build_controller()) is None
np.save(sys.argv[1], single.simulate(cfg, duration=0.3).state)
assert 'numba' not in sys.modules
"""


def test_without_a_compiler_urdf_runs_take_the_numpy_loop_and_say_why(tmp_path, monkeypatch):
    env = dict(os.environ, CXX=str(tmp_path / 'no-such-compiler'), SMC_CONTROL_COMPILED='1',
               XDG_CACHE_HOME=str(tmp_path / 'cache'))
    done = subprocess.run([sys.executable, '-c', SCRIPT, str(tmp_path / 'state.npy')], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 2, lines  # building (one line), then why it could not
    assert lines[0].startswith('smc_control: building the Pinocchio bridge')
    assert lines[1].startswith('smc_control: URDF runs take the numpy loop: cannot build the '
                               'Pinocchio bridge (')
    assert 'no-such-compiler' in lines[1]
    # nothing half-built is left in the cache
    folder = tmp_path / 'cache' / 'smc_control' / 'pinocchio_bridge'
    assert [path.name for path in folder.rglob('*') if path.is_file()] == []
    # the numbers of the numpy loop, as the compiled loop gives them with the bridge
    from smc_control import config
    from smc_control.loop import single
    monkeypatch.setenv('SMC_CONTROL_COMPILED', '1')
    cfg = config.build('urdf', 'smc', overrides={'plant.urdf': 'ur5e', 'plant.friction': True})
    assert np.array_equal(np.load(tmp_path / 'state.npy'),
                          single.simulate(cfg, duration=0.3).state)
