"""The compiled closed loop gives what the numpy loop gives, and takes only the runs it can."""

import importlib.util
import os
import tempfile

import numpy as np
import pytest
from smc_control import config
from smc_control.controllers.arm_smc import ArmSMC
from smc_control.loop import compiled
from smc_control.loop import single
from smc_control.loop.batch import simulate_batch
from smc_control.loop.plant import SimulationDiverged

#: runs with a compiled form: it gives the numpy loop's results bit for bit
RUNS = [
    ('arm', 'smc', {}), ('arm', 'smc', {'smc.switching': 'saturation'}),
    ('arm', 'smc', {'smc.switching': 'super_twisting'}), ('arm', 'computed_torque', {}),
    ('arm', 'backstepping', {}),
    ('arm', 'backstepping', {'backstepping.switching': 'saturation',
                             'backstepping.eta': [2.0, 0.5]}),
    ('arm', 'smc', {'plant.model': 'p_vector', 'plant.friction': True,
                    'plant.disturbance': True, 'substeps': 3}),
    ('pendulum', 'smc', {}),
    ('pendulum', 'smc', {'smc.switching': 'super_twisting', 'plant.disturbance': True}),
    ('arm', 'smc', {'smc.switching': 'implicit'}),
    ('pendulum', 'smc', {'smc.switching': 'implicit', 'plant.disturbance': True, 'rate': 500.0}),
    ('pendulum', 'smc', {'smc.switching': 'implicit_tde', 'plant.disturbance': True}),
    ('arm', 'backstepping', {'backstepping.switching': 'implicit_tde', 'plant.model': 'p_vector',
                             'plant.friction': True, 'plant.disturbance': True}),
    # URDF arms through Pinocchio (the bridge): damping, Coulomb friction, disturbance, 6 joints
    ('urdf', 'smc', {'plant.urdf': 'thesis_arm'}),
    ('urdf', 'smc', {'plant.urdf': 'ur5e', 'plant.mass_scale': 1.2, 'plant.friction': True,
                     'smc.switching': 'saturation'}),
    ('urdf', 'backstepping', {'plant.urdf': 'liu_arm', 'plant.disturbance': True,
                              'plant.friction': True}),
    ('urdf', 'computed_torque', {'plant.urdf': 'ur5e', 'plant.disturbance': True}),
    # a step reference (the compiled loop samples the reference too)
    ('arm', 'computed_torque', {'reference.kind': 'step', 'reference.amplitude': [0.5, -0.3],
                                'reference.step_time': 0.25, 'reference.offset': [0.1, 0.0]}),
]
SIGNALS = ('state', 'command', 'effort', 'internals')
#: the reference a run followed: the compiled loop computes it as it goes
REFERENCE = ('ref_position', 'ref_velocity', 'ref_acceleration')


@pytest.fixture(autouse=True)
def always_compiled(monkeypatch):
    """Every run with a compiled form takes it, however short (not only where it pays)."""
    monkeypatch.setenv('SMC_CONTROL_COMPILED', '1')


def numpy_loop(monkeypatch, function, *args, **kwargs):
    with monkeypatch.context() as patch:
        patch.setenv('SMC_CONTROL_COMPILED', '0')
        return function(*args, **kwargs)


def assert_same(a, b, names):
    for name in names:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name


@pytest.mark.parametrize('system, controller, overrides', RUNS)
def test_single_runs_equal_the_numpy_loop(monkeypatch, system, controller, overrides):
    cfg = config.build(system, controller, overrides=overrides)
    assert compiled.plan(cfg.system.build_model(cfg.plant), cfg.build_controller()) is not None
    fractions = []
    fast = single.simulate(cfg, duration=2.0, progress=fractions.append)
    slow = numpy_loop(monkeypatch, single.simulate, cfg, duration=2.0)
    assert_same(fast, slow, SIGNALS + REFERENCE)
    assert np.abs(fast.effort).max() > 0.1  # a real run, not zeros
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and len(fractions) >= 50


@pytest.mark.parametrize('system, controller, overrides', [
    ('pendulum', 'smc', {'plant.disturbance': True, 'substeps': 3}),
    ('arm', 'smc', {'smc.switching': 'saturation', 'substeps': 2}),
    ('arm', 'computed_torque', {})])
def test_continuous_runs_equal_the_numpy_loop(monkeypatch, system, controller, overrides):
    cfg = config.build(system, controller, overrides=overrides)
    fast = single.simulate(cfg, duration=0.5, continuous=True)
    slow = numpy_loop(monkeypatch, single.simulate, cfg, duration=0.5, continuous=True)
    assert_same(fast, slow, SIGNALS + REFERENCE)
    sampled = single.simulate(cfg, duration=0.5)
    assert np.array_equal(fast.ref_position, sampled.ref_position)
    assert fast.command[0].tolist() == sampled.command[0].tolist()  # the same first sample
    assert not np.array_equal(fast.state, sampled.state)  # and a law evaluated in between


@pytest.mark.parametrize('overrides, message', [
    ({'state_limit': 3.0}, 'left |x| <= 3 at t = 0.'),  # the arm's rates reach 3.6 rad/s
    ({'smc.k': [1e308, 1e308]}, 'controller smc returned a non-finite effort at t = 0.0000 s'),
])
def test_divergence_stops_both_loops_with_the_same_message(monkeypatch, overrides, message):
    cfg = config.build('arm', 'smc', overrides=overrides)
    with pytest.raises(SimulationDiverged) as fast:
        single.simulate(cfg, duration=2.0)
    with pytest.raises(SimulationDiverged) as slow:
        numpy_loop(monkeypatch, single.simulate, cfg, duration=2.0)
    assert str(fast.value) == str(slow.value)
    assert message in str(fast.value)


def test_the_cache_folder_is_named_by_the_compiled_sources(monkeypatch, tmp_path):
    from smc_control.loop.compiled import kernels as loops
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'cache'))
    monkeypatch.delenv('NUMBA_CACHE_DIR', raising=False)
    folder = loops._cache_directory()
    assert os.path.dirname(folder) == str(tmp_path / 'cache' / 'smc_control' / 'numba')
    assert os.access(folder, os.W_OK)
    # another text of an equation's module: another folder
    module = tmp_path / 'edited.py'
    module.write_text('def law(x):\n    return 2.0 * x\n')
    spec = importlib.util.spec_from_file_location('edited', module)
    edited = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(edited)
    monkeypatch.setattr(loops, 'EQUATIONS', loops.EQUATIONS + (edited.law,))
    assert os.path.basename(loops._cache_directory()) != os.path.basename(folder)
    # an unusable cache home: the temporary directory instead
    blocker = tmp_path / 'not_a_folder'
    blocker.write_text('')
    monkeypatch.setenv('XDG_CACHE_HOME', str(blocker))
    assert loops._cache_directory().startswith(tempfile.gettempdir())


@pytest.mark.parametrize('system, controller, overrides', RUNS[1:5] + RUNS[10:12] + RUNS[13:15])
def test_batches_equal_the_numpy_loop_serial_or_threaded(monkeypatch, system, controller,
                                                         overrides):
    cfg = config.build(system, controller, overrides=overrides)
    rng = np.random.default_rng(3)
    if system == 'urdf':  # light to heavy arms, more or less friction: some overshoot
        plants = [{'mass_scale': float(a), 'friction_coeff': float(b)}
                  for a, b in rng.uniform([0.5, 0.0], [2.0, 0.5], (40, 2))]
        gains = [{'k': [float(v)] * len(cfg.system.joint_names)}
                 for v in rng.uniform(0.1, 10.0, 40)]
        bound = 1.03  # the reference starts 1 rad away
    elif system == 'arm':  # light to heavy arms: some leave the 1 rad error bound
        plants = [{'m1': float(a), 'm2': float(b)} for a, b in rng.uniform(0.2, 4.0, (40, 2))]
        name = {'smc': 'k', 'computed_torque': 'kp', 'backstepping': 'c2'}[controller]
        gains = [{name: [float(v), 5.0]} for v in rng.uniform(1.0, 30.0, 40)]
        bound = 1.0
    else:  # poles from light to heavy: some overshoot the initial error of pi/60 by 3 %
        plants = [{'m': float(m)} for m in rng.uniform(0.05, 2.0, 40)]
        gains = [{'c2': float(c), 'eta': float(e)} for c, e in rng.uniform(0.0, 20.0, (40, 2))]
        bound = 0.054
    options = {'duration': 1.5, 'metrics_from': 0.5, 'envelope_every': 7, 'record': True,
               'divergence_error': bound}
    threaded = simulate_batch(cfg, plants, gains, **options)
    serial = simulate_batch(cfg, plants, gains, serial=True, **options)
    slow = numpy_loop(monkeypatch, simulate_batch, cfg, plants, gains, **options)
    names = ('rmse', 'itae', 'effort_peak', 'chattering', 'diverged', 'diverged_at', 'state',
             'effort', 'envelope_parts', 'envelope_time')
    assert_same(threaded, serial, names)
    assert_same(threaded, slow, names)
    assert 0 < threaded.diverged.sum() < 40
    # a retired member is frozen at zero with zero effort from the period after it diverged
    frozen = 0
    for member in np.flatnonzero(threaded.diverged):
        after = threaded.time > threaded.diverged_at[member]
        assert not threaded.state[after, member].any() and not threaded.effort[after, member].any()
        frozen += after.sum()
    assert frozen > 0


@pytest.mark.parametrize('system, controller, overrides', [
    ('arm', 'rbf_smc', {}), ('arm', 'smc', {'smc.switching': 'tanh'}),
    ('pendulum', 'rbf_smc', {}), ('cartpole', 'smc', {}), ('urdf', 'rbf_smc', {})])
def test_runs_without_a_compiled_form_take_the_numpy_loop(system, controller, overrides):
    cfg = config.build(system, controller, overrides=overrides)
    assert compiled.plan(cfg.system.build_model(cfg.plant), cfg.build_controller()) is None


def test_a_subclass_or_the_switch_sends_a_compiled_pair_to_numpy(monkeypatch):
    cfg = config.build('arm', 'smc')
    model = cfg.system.build_model(cfg.plant)

    class Tweaked(ArmSMC):
        def update(self, t, x, reference):
            tau, internals = super().update(t, x, reference)
            return 0.5 * tau, internals

    tweaked = Tweaked(cfg.system.build_model(cfg.plant, nominal=True), cfg.dt, {},
                      cfg.trajectory())
    assert compiled.plan(model, tweaked) is None
    assert compiled.plan(model, cfg.build_controller()) is not None
    monkeypatch.setenv('SMC_CONTROL_COMPILED', '0')
    assert compiled.plan(model, cfg.build_controller()) is None


def test_each_compilable_law_is_stated_once_for_both_loops(monkeypatch):
    """The numpy update and the compiled dispatch call the same module function, ``law``."""
    import sys
    from smc_control.loop.compiled import registry
    from smc_control.trajectories import ReferencePoint
    for cls in registry.LAWS:
        module = sys.modules[cls.__module__]
        assert module.law in registry.EQUATIONS, cls.__name__
        assert cls.GAINS and all(name in {p.name for p in cls.PARAMS} for name in cls.GAINS)
        system = 'pendulum' if cls.__name__.startswith('Pendulum') else 'arm'
        cfg = config.build(system, cls.name)
        controller = cfg.build_controller()
        calls = []

        def spy(*args, law=module.law):
            calls.append(args)
            return law(*args)
        monkeypatch.setattr(module, 'law', spy)
        n = len(cfg.system.joint_names)
        reference = ReferencePoint(np.full(n, 0.1), np.zeros(n), np.zeros(n))
        controller.update(0.0, np.zeros(2 * n), reference)
        assert len(calls) == 1, cls.__name__
        gains = calls[0][5]  # in GAINS order
        assert [np.asarray(g).tolist() for g in gains] == \
            [np.asarray(controller.params[name], dtype=float).tolist() for name in cls.GAINS]


def test_the_compiled_reference_is_numpys_to_the_last_bit():
    from smc_control.trajectories import Trajectory
    rng = np.random.default_rng(7)
    times = np.concatenate([np.arange(5000) * 1e-3, np.sort(rng.uniform(0.0, 1e4, 20000))])
    for kind in ('sine', 'step'):
        trajectory = Trajectory({'kind': kind, 'amplitude': rng.uniform(-3.0, 3.0, 3),
                                 'omega': rng.uniform(0.0, 50.0, 3),
                                 'phase': rng.uniform(-4.0, 4.0, 3),
                                 'offset': rng.uniform(-1.0, 1.0, 3), 'step_time': 0.37})
        fast, slow = compiled.sample(trajectory, times), trajectory.sample(times)
        for name in fast._fields:
            assert np.array_equal(getattr(fast, name), getattr(slow, name)), (kind, name)
        moving = fast.acceleration if kind == 'sine' else fast.position
        assert (np.ptp(moving, axis=0) > 0.1).all()  # a real reference, not constants


def test_unknown_codes_raise_and_never_run_another_law():
    from smc_control.loop.compiled import kernels, registry
    from smc_control.loop.plant import PlantIntegrator
    cfg = config.build('arm', 'smc')
    model, controller = cfg.system.build_model(cfg.plant), cfg.build_controller()
    for model_code, law_code in ((99, registry.ARM_SMC), (registry.ARM, 99)):
        with pytest.raises(ValueError, match='no compiled'):
            registry.check(model_code, law_code)
        plan = compiled.plan(model, controller)
        plan.model, plan.law = model_code, law_code
        plant = PlantIntegrator(model, cfg.dt, 1, cfg.run['initial_state'], 1e6)
        steps = 5
        refs = cfg.trajectory().sample(np.arange(steps) * cfg.dt)
        arrays = (np.empty((steps, 4)), np.empty((steps, 2)), np.empty((steps, 2)),
                  np.empty((steps, 2)))
        with pytest.raises(ValueError, match='no compiled'):
            compiled.run(plan, plant, refs, steps, arrays, controller.name)
        # inside the loop, where numba's threads cannot raise, an unknown code gives NaN: a
        # non-finite command at the first period, nothing else (the law's nominal model is
        # dispatched by the model's code too), and so does each dispatch run as plain Python
        out, terms = np.zeros(4), registry.terms(model_code, np.ones(4))
        registry.derivative(model_code, 0.0, np.ones(4), terms, np.ones(2), plan.plant[0], out)
        registry.inverse_dynamics(model_code, np.ones(4), terms, np.ones(2), plan.nominal[0],
                                  out[:2])
        assert np.isnan(out).all() == (model_code == 99)
        status, k = kernels.run(model_code, law_code, plan.named, 0, steps, plant.state.copy(),
                                plan.state[0], plan.plant[0], plan.nominal[0], plan.gains[0],
                                *refs, cfg.dt, 1, np.full(2, 1e6), 1e6, *arrays, 1,
                                np.empty((kernels.WORK_ROWS, 4)))
        assert (status, k) == (1, 0)
