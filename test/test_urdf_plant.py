"""URDF arms through Pinocchio: the thesis physics checked by the field's reference library."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pinocchio
import pytest
from ros_helpers import ROOT
from smc_control.cli import main
from smc_control.config import build, ConfigError
from smc_control.descriptions import DIRECTORY, generate, shipped
from smc_control.loop.batch import member_config, simulate_batch
from smc_control.loop.single import simulate
from smc_control.models import cartpole, two_link_arm, urdf_arm
from smc_control.parameters import defaults
from smc_control.systems import SYSTEMS

ARM = defaults(two_link_arm.PARAMS)
ARMS = {'thesis_arm': dict(ARM, model='point_mass'), 'liu_arm': dict(ARM, model='p_vector')}
RNG = np.random.default_rng(14)


def urdf_model(name, **plant):
    return urdf_arm.UrdfArm.from_params(dict(defaults(urdf_arm.PARAMS), urdf=name, **plant))


@pytest.mark.parametrize('name', sorted(ARMS))
def test_pinocchio_terms_equal_the_analytic_arm(name):
    analytic = two_link_arm.TwoLinkArm.from_params(ARMS[name])
    model = urdf_model(name)
    q, dq = RNG.uniform(-4, 4, (200, 2)), RNG.uniform(-6, 6, (200, 2))
    tau, ddq = RNG.uniform(-30, 30, (200, 2)), RNG.uniform(-20, 20, (200, 2))
    np.testing.assert_allclose(model.mass_matrix(q), analytic.mass_matrix(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.einsum('kij,kj->ki', model.coriolis(q, dq), dq),
                               np.einsum('kij,kj->ki', analytic.coriolis(q, dq), dq),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.gravity(q), analytic.gravity(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.inverse_dynamics(q, dq, ddq),
                               analytic.inverse_dynamics(q, dq, ddq), rtol=0, atol=1e-12)
    x = np.hstack((q, dq))
    np.testing.assert_allclose(model.derivative(0.3, x, tau), analytic.derivative(0.3, x, tau),
                               rtol=0, atol=1e-12)
    # one state alone takes the unbatched path and gives the same numbers
    np.testing.assert_allclose(model.derivative(0.3, x[0], tau[0]), analytic.derivative(
        0.3, x[0], tau[0]), rtol=0, atol=1e-12)
    # Pinocchio's Coriolis matrix keeps dM/dt - 2C skew, as the controllers' proofs need
    h = 1e-6
    q0, dq0 = q[0], dq[0]
    dm = (model.mass_matrix(q0 + h * dq0) - model.mass_matrix(q0 - h * dq0)) / (2 * h)
    skew = dm - 2 * model.coriolis(q0, dq0)
    np.testing.assert_allclose(skew, -skew.T, atol=1e-7)


def test_pinocchio_terms_equal_the_analytic_cartpole():
    plant = defaults(cartpole.PARAMS)
    analytic = cartpole.CartPole.from_params(plant)
    model = urdf_model('cartpole')
    x = np.column_stack((RNG.uniform(-1, 1, 200), RNG.uniform(-3, 3, 200),
                         RNG.uniform(-2, 2, (200, 2))))
    force = RNG.uniform(-10, 10, (200, 1))
    # the pole joint is unactuated: the cart force is the URDF's first input
    tau = np.column_stack((force[:, 0], np.zeros(200)))
    np.testing.assert_allclose(model.derivative(0.0, x, tau), analytic.derivative(0.0, x, force),
                               rtol=0, atol=1e-12)
    # M, C dq and g written out from 4.10-4.11 (phi from upright, model docstring)
    phi, dphi = x[:, 1], x[:, 3]
    ml = plant['m'] * plant['l']
    mass = np.zeros((200, 2, 2))
    mass[:, 0, 0] = plant['M'] + plant['m']
    mass[:, 0, 1] = mass[:, 1, 0] = -ml * np.cos(phi)
    mass[:, 1, 1] = plant['I'] + ml * plant['l']
    np.testing.assert_allclose(model.mass_matrix(x[:, :2]), mass, rtol=0, atol=1e-12)
    velocity_terms = np.column_stack((ml * dphi ** 2 * np.sin(phi), np.zeros(200)))
    np.testing.assert_allclose(np.einsum('kij,kj->ki', model.coriolis(x[:, :2], x[:, 2:]),
                                         x[:, 2:]), velocity_terms, rtol=0, atol=1e-12)
    gravity = np.column_stack((np.zeros(200), -ml * plant['g'] * np.sin(phi)))
    np.testing.assert_allclose(model.gravity(x[:, :2]), gravity, rtol=0, atol=1e-12)
    assert model.friction(np.array([2.0, 3.0])).tolist() == [plant['b'] * 2.0, 0.0]


def test_shipped_descriptions_are_what_the_generator_writes():
    texts = generate.shipped_texts()
    assert sorted(texts) == list(shipped())
    for name, text in texts.items():
        with open(os.path.join(DIRECTORY, f'{name}.urdf')) as stream:
            assert stream.read() == text, f'{name}.urdf is stale: run make config'


def _dh(theta, d, a, alpha):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def test_ur5e_kinematics_and_masses_are_the_published_ones():
    description = urdf_arm.load('ur5e')
    assert description.joint_names == generate.UR5E_JOINTS
    model = description.pinocchio_model()
    data = model.createData()
    for _ in range(20):
        q = RNG.uniform(-math.pi, math.pi, 6)
        pinocchio.framesForwardKinematics(model, data, q)
        flange = data.oMf[model.getFrameId('tool0')]
        expected = np.eye(4)
        for angle, (d, a, alpha, _, _) in zip(q, generate.UR5E):
            expected = expected @ _dh(angle, d, a, alpha)
        np.testing.assert_allclose(flange.homogeneous, expected, atol=1e-12)
    masses = [model.inertias[i].mass for i in range(1, 7)]
    assert masses == pytest.approx([row[3] for row in generate.UR5E], abs=1e-12)
    # each centre of mass sits where the table puts it in its DH frame
    pinocchio.forwardKinematics(model, data, np.zeros(6))
    frame = np.eye(4)
    for i, (d, a, alpha, _, com) in enumerate(generate.UR5E, start=1):
        frame = frame @ _dh(0.0, d, a, alpha)
        centre = data.oMi[i].act(model.inertias[i].lever)
        np.testing.assert_allclose(centre, (frame @ np.r_[com, 1.0])[:3], atol=1e-12)


def test_ur5e_inertias_and_ratings_are_universal_robots_ones():
    description = urdf_arm.load('ur5e')
    model = description.pinocchio_model()
    for i, (values, roll) in enumerate(generate.UR5E_TENSORS, start=1):
        rotation = pinocchio.rpy.rpyToMatrix(roll, 0.0, 0.0)
        published = generate.tensor(values)
        np.testing.assert_allclose(model.inertias[i].inertia,
                                   rotation @ published @ rotation.T, atol=1e-15)
    # spot checks of ur_description's ur5e/physical_parameters.yaml, typed from the file:
    # the upper arm's and the forearm's moments about their own y axes (issue 26)
    assert model.inertias[2].inertia[1, 1] == pytest.approx(0.33388086, abs=1e-12)
    assert model.inertias[3].inertia[1, 1] == pytest.approx(0.07879254, abs=1e-12)
    # the joint ratings of its joint_limits.yaml, as this parser and Pinocchio read them
    assert description.effort_limits == (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
    assert model.effortLimit.tolist() == list(description.effort_limits)
    assert model.velocityLimit.tolist() == pytest.approx([math.pi] * 6)


def test_a_urdf_plant_holds_each_joint_to_its_rating_and_analyze_says_for_how_long(tmp_path):
    from smc_control.analysis import report
    from smc_control.bag.reader import read_run
    from smc_control.bag.writer import write_result
    config = build('urdf', 'smc', overrides={'plant.urdf': 'ur5e', 'smc.k': [400.0] * 6,
                                             'smc.switching': 'sign'})
    result = simulate(config, duration=0.5)
    rated = np.array(generate.UR5E_EFFORT)
    assert np.all(np.abs(result.effort) <= rated)
    at = np.abs(result.effort) == rated
    assert at[:, 3:].any()  # the wrists' 28 N m is reached, the run's 500 N m is not
    write_result(result, str(tmp_path / 'rated'))
    analyzed = report.analyze(read_run(str(tmp_path / 'rated')))
    effort = analyzed['segments'][0]['effort']
    for i, name in enumerate(effort):
        assert effort[name]['effort_limit'] == rated[i]
        assert effort[name]['time_at_limit'] == pytest.approx(at[:, i].sum() * 1e-3, abs=1e-9)
    assert 'at the effort limit: ' in report.format_text(analyzed)


@pytest.mark.parametrize('controller', ['smc', 'rbf_smc'])
def test_the_ur5e_scenario_tracks_within_its_ratings(controller):
    result = simulate(build('urdf', controller, params_files=[UR5E_PARAMS]), duration=4.0)
    after_start = result.time >= 0.05  # the arm starts at rest, its reference does not
    peaks = np.abs(result.effort[after_start]).max(axis=0)
    assert np.all(peaks < np.array(generate.UR5E_EFFORT)), peaks


CLOSED_LOOP = [('smc', {}), ('smc', {'switching': 'saturation'}), ('rbf_smc', {}),
               ('computed_torque', {}), ('backstepping', {'switching': 'tanh'})]


@pytest.mark.parametrize('name', sorted(ARMS))
@pytest.mark.parametrize('controller,gains', CLOSED_LOOP)
def test_closed_loop_through_the_urdf_plant_equals_the_analytic_run(name, controller, gains):
    disturbed = {'plant.friction': True, 'plant.disturbance': True}
    gains = {f'{controller}.{k}': v for k, v in gains.items()}
    analytic = build('arm', controller, overrides={
        **disturbed, **gains, 'plant.model': ARMS[name]['model']})
    through_urdf = build('urdf', controller, overrides={**disturbed, **gains,
                                                        'plant.urdf': name})
    a, u = simulate(analytic, duration=3.0), simulate(through_urdf, duration=3.0)
    assert u.labels == a.labels
    np.testing.assert_allclose(u.state, a.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u.effort, a.effort, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u.internals, a.internals, rtol=0, atol=1e-9)
    assert np.abs(u.state).max() > 0.5  # the runs move: the comparison is not of two rests


UR5E_PARAMS = os.path.join(ROOT, 'config', 'ur5e.yaml')


@pytest.mark.parametrize('controller', ['smc', 'rbf_smc'])
def test_the_ur5e_is_tracked_offline_despite_a_heavier_plant(controller):
    config = build('urdf', controller, params_files=[UR5E_PARAMS])
    assert config.system.joint_names == generate.UR5E_JOINTS
    assert config.plant['mass_scale'] == 1.2 and config.plant['friction']
    result = simulate(config, duration=4.0)
    assert result.state.shape == (4000, 12) and result.effort.shape == (4000, 6)
    assert result.labels[:6] == tuple(f's{i}' for i in range(1, 7))
    late = result.time >= 2.0
    rmse = np.sqrt(np.mean((result.ref_position - result.position())[late] ** 2, axis=0))
    assert np.all(rmse < (5e-3 if controller == 'smc' else 0.05)), rmse
    # the nominal controller alone (no switching, no learning) does not get there
    passive_rmse = np.sqrt(np.mean((result.ref_position - simulate(
        build('urdf', 'computed_torque', params_files=[UR5E_PARAMS]), duration=4.0).position())[
            late] ** 2, axis=0))
    assert passive_rmse.max() > 5 * rmse.max()


def test_batch_members_of_a_urdf_arm_equal_single_runs():
    config = build('urdf', 'smc', overrides={'plant.urdf': 'ur5e', 'reference.amplitude': 0.3,
                                             'smc.switching': 'saturation'})
    plants = [{'mass_scale': 0.8}, {'mass_scale': 1.25, 'friction_coeff': 0.5}, {}]
    gains = [{'lambda': [8.0] * 6}, {}, {'k': [2.0] * 6}]
    batch = simulate_batch(config, plants=plants, gains=gains, duration=1.0, record=True)
    for k, (plant, gain) in enumerate(zip(plants, gains)):
        single = simulate(member_config(config, plant, gain), duration=1.0)
        np.testing.assert_allclose(batch.state[:, k], single.state, rtol=0, atol=1e-12)
    assert np.abs(batch.state[:, 0] - batch.state[:, 1]).max() > 1e-4  # members differ


@pytest.mark.parametrize('params', [
    {'urdf': 'thesis_arm'},
    {'urdf': 'ur5e', 'friction': True, 'friction_coeff': 0.02, 'mass_scale': 1.2},
    {'urdf': 'liu_arm', 'disturbance': True, 'disturbance_amplitude': 0.5},
])
def test_the_float_path_of_a_urdf_arm_is_its_array_path_bit_for_bit(params):
    plant = dict(defaults(urdf_arm.PARAMS), **params)
    model = urdf_arm.UrdfArm.from_params(plant)
    rng = np.random.default_rng(3)
    n = model.n_joints
    for _ in range(20):
        t, x, u = rng.uniform(0, 10), rng.normal(size=2 * n), rng.normal(size=n) * 5
        x[n:][rng.random(n) < 0.3] = 0.0  # Coulomb friction's sign at rest
        assert model.derivative_floats(t, x.tolist(), u.tolist()) == \
            model.derivative(t, x, u).tolist()


BAD = {
    'not xml': '<robot name="x"><link',
    'dtd': '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "b">]><robot name="x"/>',
    'continuous': '<robot name="x"><link name="a"/><link name="b"><inertial><mass value="1"/>'
                  '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
                  '<joint name="j" type="continuous"><parent link="a"/><child link="b"/>'
                  '</joint></robot>',
    'bad inertia': '<robot name="x"><link name="a"/><link name="b"><inertial><mass value="1"/>'
                   '<inertia ixx="nan" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
                   '</link><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
                   '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
    'negative inertia': '<robot name="x"><link name="a"/><link name="b"><inertial>'
                        '<mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="-5" iyz="0" '
                        'izz="1"/></inertial></link><joint name="j" type="revolute"><parent '
                        'link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" '
                        'upper="1" effort="1" velocity="1"/></joint></robot>',
    'inertia off the triangle': '<robot name="x"><link name="a"/><link name="b"><inertial>'
                                '<mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" '
                                'iyz="0" izz="3"/></inertial></link><joint name="j" '
                                'type="revolute"><parent link="a"/><child link="b"/><axis '
                                'xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
                                'velocity="1"/></joint></robot>',
    'a thousand joints': '<robot name="x"><link name="l0"/>' + ''.join(
        f'<link name="l{i + 1}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" '
        f'iyy="1" iyz="0" izz="1"/></inertial></link><joint name="j{i}" type="revolute">'
        f'<parent link="l{i}"/><child link="l{i + 1}"/><axis xyz="0 0 1"/><limit lower="-1" '
        'upper="1" effort="1" velocity="1"/></joint>' for i in range(1000)) + '</robot>',
    'unknown parent link': '<robot name="x"><link name="a"/><link name="b"><inertial>'
                           '<mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" '
                           'iyz="0" izz="1"/></inertial></link><joint name="j" '
                           'type="revolute"><parent link="zz"/><child link="b"/><axis '
                           'xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
                           'velocity="1"/></joint></robot>',  # urdfdom's own stderr: no more
    'no joint': '<robot name="x"><link name="a"/></robot>',
    'massless': '<robot name="x"><link name="a"/><link name="b"/><joint name="j" '
                'type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
                '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
}


@pytest.mark.parametrize('case', sorted(BAD))
def test_a_bad_description_is_refused_in_one_line(case, tmp_path):
    path = tmp_path / f'{case.replace(" ", "_")}.urdf'
    path.write_text(BAD[case])
    with pytest.raises(ConfigError) as error:
        build('urdf', 'smc', overrides={'plant.urdf': str(path)})
    assert '\n' not in str(error.value) and str(path) in str(error.value)
    run = subprocess.run([sys.executable, '-m', 'smc_control.cli', 'simulate', '--system',
                          'urdf', '--set', f'plant.urdf={path}', '--duration', '0.01'],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert 'Traceback' not in run.stderr and os.listdir(tmp_path) == [path.name]


def test_unknown_names_and_missing_files_are_refused():
    with pytest.raises(ConfigError, match='no shipped robot description'):
        build('urdf', 'smc', overrides={'plant.urdf': 'nosuch'})
    with pytest.raises(ConfigError, match='cannot read robot description'):
        build('urdf', 'smc', overrides={'plant.urdf': '/nonexistent/arm.urdf'})
    # sizes follow the description: a 2-joint gain list does not fit the UR5e
    with pytest.raises(ConfigError, match='needs 6 values'):
        build('urdf', 'smc', overrides={'plant.urdf': 'ur5e', 'smc.lambda': [1.0, 2.0]})


def test_analysis_takes_units_and_inputs_from_the_urdf(tmp_path, capsys):
    """A URDF arm's joints are not known in advance: the bag's plant gives their units."""
    bag = tmp_path / 'bag'
    assert main(['simulate', '--system', 'urdf', '--set', 'plant.urdf=cartpole', '--duration',
                 '0.2', '--quiet', '--bag', str(bag)]) == 0
    out = tmp_path / 'report.json'
    assert main(['analyze', str(bag), '--json', str(out)]) == 0
    report = json.loads(out.read_text())
    # the cart is prismatic (m, a force), the pole revolute (rad, a torque): no common unit
    assert report['units']['joints'] == {'cart': 'm', 'pole': 'rad'}
    assert report['units']['effort'] == SYSTEMS['urdf'].effort_unit
    assert list(report['segments'][0]['effort']) == ['u0', 'u1']
    assert 'cart (u = m)' in capsys.readouterr().out
    pole_on_a_rail = SYSTEMS['urdf'].specialize({'urdf': 'cartpole'})
    assert pole_on_a_rail.inputs == ('force cart', 'torque pole')
    six = SYSTEMS['urdf'].specialize({'urdf': 'ur5e'})
    assert six.effort_unit == 'N m' and set(six.units.values()) == {'rad'}


def test_the_rbf_approximation_of_a_urdf_arm_is_reported_on_all_its_joints(tmp_path):
    """The thesis arm as a URDF: the same approximation error as the analytic arm's run."""
    reports = {}
    # the analytic arm's rbf_smc scenario is Liu's arm with friction: set the plain 3.55 arm
    plants = {'urdf': ['plant.urdf=thesis_arm'],
              'arm': ['plant.model=point_mass', 'plant.friction=false', 'plant.disturbance=false']}
    for system, plant in plants.items():
        bag = tmp_path / system
        settings = [arg for value in plant for arg in ('--set', value)]
        assert main(['simulate', '--system', system, '--controller', 'rbf_smc', '--duration',
                     '0.5', '--quiet', '--bag', str(bag)] + settings) == 0
        out = tmp_path / f'{system}.json'
        assert main(['analyze', str(bag), '--json', str(out)]) == 0
        reports[system] = json.loads(out.read_text())['segments'][0]['approximation']['f']
    assert reports['arm']['reference_rms'] > 0
    for key in ('rmse', 'reference_rms'):
        assert math.isclose(reports['urdf'][key], reports['arm'][key], rel_tol=1e-9)
