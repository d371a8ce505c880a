"""robot_sim over real DDS: a UR5e tracked at 1 kHz in realtime, and /robot_description."""

import os
import signal
import xml.etree.ElementTree as ElementTree

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import ROOT, seconds_of, Watcher
from sensor_msgs.msg import JointState
from smc_control.descriptions import generate
from smc_control.models import two_link_arm
from smc_control.parameters import defaults
from std_msgs.msg import String

pytestmark = pytest.mark.ros

UR5E = os.path.join(ROOT, 'config', 'ur5e.yaml')
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def movable_joints(urdf: str) -> list:
    robot = ElementTree.fromstring(urdf)
    return [j.get('name') for j in robot.findall('joint') if j.get('type') != 'fixed']


def homogeneous(xyz, quaternion) -> np.ndarray:
    """Return the 4x4 transform of a translation and a unit quaternion (x, y, z, w)."""
    x, y, z, w = quaternion
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, xyz
    return out


def dh(theta, d, a, alpha) -> np.ndarray:
    """Return the standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def read_bag(bag) -> dict:
    """Decode the bag with the mcap library (not the package's reader)."""
    (name,) = [n for n in os.listdir(bag) if n.endswith('.mcap')]
    topics = {}
    with open(os.path.join(bag, name), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            topics.setdefault(channel.topic, []).append((message.log_time, decoded))
    return topics


@pytest.mark.parametrize('controller', ['smc', 'rbf_smc'])
def test_ur5e_is_tracked_in_realtime_at_1khz(procs, tmp_path, controller):
    bag = tmp_path / 'ur5e'
    # until stopped, and stopped once this watcher has seen 3 s of it: a realtime run does
    # not wait for subscribers, and on a loaded host a run of a fixed 3 s had ended before
    # discovery matched it with the watcher
    with Watcher(procs.domain) as watcher:
        descriptions = watcher.watch(String, '/robot_description', LATCHED)
        states = watcher.watch(JointState, '/joint_states')
        sim = procs.start('robot_sim', '--ros-args', '--params-file', UR5E, '-p',
                          'mode:=realtime', '-p', 'duration:=0.0', '-p',
                          f'controller:={controller}', '-p', f'bag:={bag}')
        watcher.spin_until(lambda: descriptions and states, sim, what='description and states')
        # robot_state_publisher's contract: the URDF names the joints of /joint_states
        assert movable_joints(descriptions[0].data) == list(states[-1].name) \
            == list(generate.UR5E_JOINTS)
        watcher.spin_until(lambda: seconds_of(states[-1].header.stamp) >= 3.0, sim,
                           what='3 s of states')
    sim.send_signal(signal.SIGINT)
    assert procs.wait(sim, timeout=120) == 0, procs.output(sim)
    topics = read_bag(bag)
    rows = [m for _, m in topics['/joint_states']]
    references = [m for _, m in topics['/reference']]
    assert len(rows) >= 3000 and all(list(m.name) == list(generate.UR5E_JOINTS) for m in rows)
    # 1 kHz of simulated time from the first state on, with TF of every link each step
    stamps = np.array([seconds_of(m.header.stamp) for m in rows])
    np.testing.assert_allclose(np.diff(stamps), 1e-3, atol=1e-9)
    assert len(topics['/tf']) == len(rows) and len(topics['/robot_description']) == 1
    rows, stamps = rows[:3000], stamps[:3000]
    position = np.array([m.position for m in rows])
    desired = {r.header.stamp.sec * 10**9 + r.header.stamp.nanosec: r.points[0].positions
               for r in references}
    late = stamps >= 2.0
    wanted = np.array([desired[round(t * 1e9)] for t in stamps[late]])
    rmse = np.sqrt(np.mean((wanted - position[late]) ** 2, axis=0))
    assert np.all(rmse < (0.01 if controller == 'smc' else 0.06)), rmse
    effort = np.array([m.effort for m in rows])
    assert np.all(np.isfinite(effort)) and np.abs(effort[:, 1]).max() > 10.0  # it holds the arm
    (status, *_), *_ = [m.status for _, m in topics['/diagnostics']]
    assert status.name == 'robot_sim: control loop'
    # the flange on /tf_static: the tool where the DH table puts it, composed from the
    # bag's transforms as a TF listener does
    (_, static), = topics['/tf_static']
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == \
        [('wrist_3_link', 'tool0')]
    for row in (0, 2999):
        chain = np.eye(4)
        for transform in list(topics['/tf'][row][1].transforms) + list(static.transforms):
            t, r = transform.transform.translation, transform.transform.rotation
            chain = chain @ homogeneous([t.x, t.y, t.z], [r.x, r.y, r.z, r.w])
        expected = np.eye(4)
        for angle, (d, a, alpha, _, _) in zip(position[row], generate.UR5E):
            expected = expected @ dh(angle, d, a, alpha)
        np.testing.assert_allclose(chain, expected, atol=1e-12)


def test_every_plant_publishes_its_urdf_latched(procs):
    sim = procs.start('arm_sim', '--ros-args', '-p', 'duration:=0.0', '-p', 'plant_only:=true',
                      '-p', 'mode:=realtime', '-p', 'plant.model:=p_vector')
    with Watcher(procs.domain) as watcher:
        states = watcher.watch(JointState, '/joint_states')
        watcher.spin_until(lambda: states, sim, what='the plant running')
        # a late subscriber still gets it: transient local, as robot_state_publisher expects
        descriptions = watcher.watch(String, '/robot_description', LATCHED)
        watcher.spin_until(lambda: descriptions, sim, what='/robot_description')
    urdf = descriptions[0].data
    assert movable_joints(urdf) == ['joint1', 'joint2'] == list(states[-1].name)
    # the plant it simulates: Liu's p-vector realized as links
    assert urdf == generate.arm(dict(defaults(two_link_arm.PARAMS), model='p_vector'))
    assert 'p=[2.9, 0.76, 0.87, 3.04, 0.87]' in urdf
