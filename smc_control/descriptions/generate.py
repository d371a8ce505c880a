"""
URDF text of the thesis systems (from their analytic parameters) and of a UR5e.

Every description is a fixed-base serial chain: each joint's child link
carries the inertia that the analytic model gives it, so Pinocchio's M(q),
C(q, dq) and g(q) of the file equal the model's (``test_urdf_plant`` checks
this to 1e-12).  Conventions of the planar systems: the chain lies in the x-z
plane, gravity is -z, and revolute joints turn about -y so that a positive
angle raises a link pointing along +x (the arm's angles are measured from the
horizontal, thesis 3.24) and tips a pole pointing along +z toward -x (the
cart-pole's phi, ``models.cartpole``).
"""

from dataclasses import dataclass
import math
import os
from typing import Optional, Sequence, Tuple

import numpy as np


Vector = Tuple[float, float, float]
#: ixx, ixy, ixz, iyy, iyz, izz about the centre of mass [kg m^2]
Inertia = Tuple[float, float, float, float, float, float]
ZERO = (0.0, 0.0, 0.0)
PLANAR_AXIS = (0.0, -1.0, 0.0)


@dataclass(frozen=True)
class Shape:
    """
    A primitive of a link's visual geometry, in the link frame; dynamics ignore it.

    ``size``: a cylinder's (length, radius), along its own z; a box's (x, y, z)
    sides; a sphere's (radius,).
    """

    kind: str
    size: Tuple[float, ...]
    xyz: Vector = ZERO
    rpy: Vector = ZERO


def rod(start: Vector, end: Vector, radius: float) -> Shape:
    """Return a cylinder from ``start`` to ``end``, two points of the link's x-z plane."""
    dx, dz = end[0] - start[0], end[2] - start[2]
    middle = tuple((a + b) / 2.0 for a, b in zip(start, end))
    return Shape('cylinder', (math.hypot(dx, dz), radius), middle, (0.0, math.atan2(dx, dz), 0.0))


@dataclass(frozen=True)
class Joint:
    """One joint and the link it moves."""

    name: str
    kind: str
    child: str
    mass: float
    com: Vector = ZERO
    inertia: Inertia = (0.0,) * 6
    xyz: Vector = ZERO
    rpy: Vector = ZERO
    axis: Vector = (0.0, 0.0, 1.0)
    damping: float = 0.0
    visuals: Tuple[Shape, ...] = ()
    #: rated effort [N m or N] and speed [rad/s or m/s]; the analytic systems' are not rated
    limit: Tuple[float, float] = (1000.0, 100.0)


def _numbers(values) -> str:
    return ' '.join(repr(float(v)) for v in values)


def _visual(shape: Shape) -> str:
    if shape.kind == 'cylinder':
        geometry = f'<cylinder length="{shape.size[0]!r}" radius="{shape.size[1]!r}"/>'
    elif shape.kind == 'box':
        geometry = f'<box size="{_numbers(shape.size)}"/>'
    else:
        geometry = f'<sphere radius="{shape.size[0]!r}"/>'
    return (f'    <visual><origin xyz="{_numbers(shape.xyz)}" rpy="{_numbers(shape.rpy)}"/>'
            f'<geometry>{geometry}</geometry></visual>')


def chain(robot: str, base: str, joints: Sequence[Joint],
          tool: Optional[Tuple[str, Vector, Vector]] = None, comment: str = '') -> str:
    """Return the URDF of a serial chain from ``base`` through ``joints`` (and a tool frame)."""
    lines = ['<?xml version="1.0"?>', f'<!-- {comment} -->' if comment else None,
             f'<robot name="{robot}">', f'  <link name="{base}"/>']
    parent = base
    for joint in joints:
        effort, velocity = (repr(float(v)) for v in joint.limit)
        lower, upper = (-10.0, 10.0) if joint.kind == 'prismatic' else (-2 * math.pi, 2 * math.pi)
        limit = (f'<limit lower="{lower!r}" upper="{upper!r}" effort="{effort}" '
                 f'velocity="{velocity}"/>')
        ixx, ixy, ixz, iyy, iyz, izz = (float(v) for v in joint.inertia)
        lines += [
            f'  <joint name="{joint.name}" type="{joint.kind}">',
            f'    <parent link="{parent}"/><child link="{joint.child}"/>',
            f'    <origin xyz="{_numbers(joint.xyz)}" rpy="{_numbers(joint.rpy)}"/>',
            f'    <axis xyz="{_numbers(joint.axis)}"/>',
            f'    {limit}',
            f'    <dynamics damping="{float(joint.damping)!r}" friction="0.0"/>',
            '  </joint>',
            f'  <link name="{joint.child}">',
            f'    <inertial><origin xyz="{_numbers(joint.com)}" rpy="0.0 0.0 0.0"/>'
            f'<mass value="{float(joint.mass)!r}"/>',
            f'      <inertia ixx="{ixx!r}" ixy="{ixy!r}" ixz="{ixz!r}" iyy="{iyy!r}" '
            f'iyz="{iyz!r}" izz="{izz!r}"/></inertial>',
            *(_visual(shape) for shape in joint.visuals),
            '  </link>']
        parent = joint.child
    if tool:
        name, xyz, rpy = tool
        lines += [f'  <joint name="{name}_joint" type="fixed">',
                  f'    <parent link="{parent}"/><child link="{name}"/>',
                  f'    <origin xyz="{_numbers(xyz)}" rpy="{_numbers(rpy)}"/>',
                  '  </joint>', f'  <link name="{name}"/>']
    lines.append('</robot>')
    return '\n'.join(line for line in lines if line is not None) + '\n'


def _planar_inertia(iyy: float) -> Inertia:
    """
    Inertia of a planar link: only the moment about the joint axis (y) enters its dynamics.

    The other two moments are those of a lamina in the plane of motion (xz),
    iyy / 2 each, so that the tensor is one a rigid body can have (the
    triangle inequality ``urdf_arm.check_inertia`` asks for); they do not act
    while every joint turns about y.
    """
    return (float(iyy) / 2.0, 0.0, 0.0, float(iyy), 0.0, float(iyy) / 2.0)


def arm(plant: dict, robot: str = 'two_link_arm') -> str:
    """
    Return the URDF of the two-link arm of ``plant`` (``models.two_link_arm.PARAMS``).

    point_mass: m1, m2 at the link ends (thesis 3.55).  p_vector: a physical arm
    with the same p (3.85): l1 = p3 / p5, link 2 of mass m2 (1 kg when
    p5^2 <= p2) at lc2 = p5 / m2 with I2 = p2 - m2 lc2^2, and link 1 with
    m1 lc1 = p4 - m2 l1 at lc1 = l1 / 2 (nearer when I1 would be negative) and
    I1 = p1 - m2 l1^2 - m1 lc1^2.
    """
    if plant['model'] == 'point_mass':
        m1, m2, l1, l2 = (float(plant[k]) for k in ('m1', 'm2', 'l1', 'l2'))
        lc1, lc2, inertia1, inertia2, reach2 = l1, l2, 0.0, 0.0, l2
        comment = f'point-mass arm of thesis 3.55: m1={m1!r}, m2={m2!r}, l1={l1!r}, l2={l2!r}'
    else:
        p1, p2, p3, p4, p5 = (float(v) for v in plant['p'])
        if p5 <= 0.0 or p3 <= 0.0:
            raise ValueError('a p-vector arm needs p3 > 0 and p5 > 0 to be drawn as links')
        m2 = 1.0 if p5 * p5 <= p2 else p5 * p5 / p2
        lc2 = p5 / m2
        inertia2 = p2 - m2 * lc2 * lc2
        l1 = p3 / p5
        moment1 = p4 - m2 * l1
        rest = p1 - m2 * l1 * l1
        if moment1 < 0.0 or rest < 0.0:
            raise ValueError('this p-vector has no physical two-link realization '
                             '(need p4 >= p3 / p5 m2 and p1 >= m2 (p3 / p5)^2)')
        lc1 = min(l1 / 2.0, rest / moment1) if moment1 > 0.0 else l1 / 2.0
        m1 = moment1 / lc1 if lc1 > 0.0 else 0.0
        inertia1 = max(rest - m1 * lc1 * lc1, 0.0)
        reach2 = 2.0 * lc2
        comment = (f'p-vector arm of thesis 3.85, p={[p1, p2, p3, p4, p5]!r}: l1={l1!r}, '
                   f'm1={m1!r}, lc1={lc1!r}, I1={inertia1!r}, m2={m2!r}, lc2={lc2!r}, '
                   f'I2={inertia2!r}')
    # each link a rod; a point mass also a ball where it sits
    balls = [(Shape('sphere', (0.05,), (lc, 0.0, 0.0)),) if plant['model'] == 'point_mass'
             else () for lc in (lc1, lc2)]
    joints = (Joint('joint1', 'revolute', 'link1', m1, (lc1, 0.0, 0.0),
                    _planar_inertia(inertia1), axis=PLANAR_AXIS,
                    visuals=(rod(ZERO, (l1, 0.0, 0.0), 0.02),) + balls[0]),
              Joint('joint2', 'revolute', 'link2', m2, (lc2, 0.0, 0.0),
                    _planar_inertia(inertia2), xyz=(l1, 0.0, 0.0), axis=PLANAR_AXIS,
                    visuals=(rod(ZERO, (reach2, 0.0, 0.0), 0.02),) + balls[1]))
    return chain(robot, 'base_link', joints, comment=comment)


def cartpole(plant: dict) -> str:
    """Return the URDF of the cart-pole of ``plant`` (``models.cartpole.PARAMS``)."""
    mass, inertia = float(plant['m']), float(plant['I'])
    length = 2.0 * float(plant['l'])
    joints = (Joint('cart', 'prismatic', 'cart_link', float(plant['M']),
                    axis=(1.0, 0.0, 0.0), damping=float(plant['b']),
                    visuals=(Shape('box', (0.3, 0.15, 0.1)),)),
              Joint('pole', 'revolute', 'pole_link', mass, (0.0, 0.0, float(plant['l'])),
                    (inertia, 0.0, 0.0, inertia, 0.0, 0.0), axis=PLANAR_AXIS,
                    visuals=(rod(ZERO, (0.0, 0.0, length), 0.01),)))
    return chain('cartpole', 'base_link', joints,
                 comment=f'cart-pole of thesis 4.10-4.11: M={plant["M"]!r}, m={mass!r}, '
                         f'l={plant["l"]!r}, I={inertia!r}, b={plant["b"]!r}')


def pendulum(plant: dict) -> str:
    """
    Return a URDF that draws the reduced pole of ``models.pendulum``: a pole on a fixed cart.

    For display only: the reduced model's dynamics include the cart it has
    eliminated, which a fixed-base chain cannot.
    """
    mass, half = float(plant['m']), float(plant['l'])
    joints = (Joint('pole', 'revolute', 'pole_link', mass, (0.0, 0.0, half),
                    _planar_inertia(mass * half * half / 3.0), axis=PLANAR_AXIS,
                    visuals=(rod(ZERO, (0.0, 0.0, 2.0 * half), 0.01),)),)
    return chain('pendulum', 'base_link', joints,
                 comment='reduced inverted pendulum of thesis 4.1-4.2 (display only: the '
                         'cart it eliminates is fixed here)')


#: UR5e, Universal Robots' published DH table and link masses and centres of mass (in the
#: DH frame of each link): (d, a, alpha, mass, centre of mass)
UR5E = (
    (0.1625, 0.0, math.pi / 2, 3.761, (0.0, -0.02561, 0.00193)),
    (0.0, -0.425, 0.0, 8.058, (0.2125, 0.0, 0.11336)),
    (0.0, -0.3922, 0.0, 2.846, (0.15, 0.0, 0.0265)),
    (0.1333, 0.0, math.pi / 2, 1.37, (0.0, -0.0018, 0.01634)),
    (0.0997, 0.0, -math.pi / 2, 1.3, (0.0, 0.0018, 0.01634)),
    (0.0996, 0.0, 0.0, 0.365, (0.0, 0.0, -0.001159)),
)
UR5E_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint')
UR5E_LINKS = ('shoulder_link', 'upper_arm_link', 'forearm_link', 'wrist_1_link',
              'wrist_2_link', 'wrist_3_link')
#: the links' rotational inertia about their centres of mass [kg m^2] (ixx, ixy, ixz, iyy, iyz,
#: izz) and the roll of the frame it is given in, from Universal Robots' ur_description
#: (Universal_Robots_ROS2_Description, config/ur5e/physical_parameters.yaml,
#: inertia_parameters.tensor and .rotation); its link frames are ours moved along z
UR5E_TENSORS = (
    ((0.00700210, 0.00000073, -0.00001053, 0.00648091, 0.00049994, 0.00657286), math.pi / 2),
    ((0.01505885, -0.00005400, 0.00000563, 0.33388086, -0.00000181, 0.33247207), 0.0),
    ((0.00399632, -0.00001365, 0.00137272, 0.07879254, -0.00000660, 0.07848510), 0.0),
    ((0.00165491, -0.00000282, -0.00000438, 0.00135962, 0.00010157, 0.00126279), math.pi / 2),
    ((0.00135617, -0.00000274, 0.00000444, 0.00127827, -0.00005048, 0.00096614), -math.pi / 2),
    ((0.00018694, 0.00000006, -0.00000017, 0.00018908, -0.00000092, 0.00025756), 0.0),
)
#: the joints' rated torque [N m] and speed [rad/s], from the same package's
#: config/ur5e/joint_limits.yaml (max_effort; max_velocity 180 deg/s)
UR5E_EFFORT = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
UR5E_VELOCITY = math.pi


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def tensor(values) -> np.ndarray:
    """Return the 3x3 inertia tensor of (ixx, ixy, ixz, iyy, iyz, izz)."""
    ixx, ixy, ixz, iyy, iyz, izz = values
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def dh_chain(robot: str, table, joint_names, link_names, inertias, limits, radii,
             comment: str) -> str:
    """
    Return the URDF of a revolute chain given by standard DH rows (d, a, alpha, mass, com).

    Joint i turns about z of DH frame i-1; its link's URDF frame is that frame
    turned by q_i, so the row's fixed part Tz(d) Tx(a) Rx(alpha) becomes the
    origin of joint i+1 (of the ``tool0`` frame after the last joint), and the
    centre of mass, given in DH frame i, is carried through it.  ``inertias``
    are (tensor, roll): each tensor given in the link frame turned by roll
    about x; ``limits`` are (effort, velocity) per joint; ``radii`` those of the
    rods that draw each link, from its joint to the next.
    """
    joints, previous = [], (ZERO, ZERO)
    for (d, a, alpha, mass, com), name, link, (values, roll), (limit, radius) in zip(
            table, joint_names, link_names, inertias, zip(limits, radii)):
        centre = np.array([a, 0.0, d]) + _rx(alpha) @ np.array(com)
        inertia = _rx(roll) @ tensor(values) @ _rx(roll).T
        inertia = np.where(np.abs(inertia) < 1e-15, 0.0, inertia)
        # drawn as a rod from this joint to the next (or to the flange)
        visuals = (rod(ZERO, (a, 0.0, d), radius),) if a or d else ()
        joints.append(Joint(name, 'revolute', link, mass, tuple(centre),
                            (inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1],
                             inertia[1, 2], inertia[2, 2]), previous[0], previous[1],
                            limit=limit, visuals=visuals))
        previous = ((a, 0.0, d), (alpha, 0.0, 0.0))
    return chain(robot, 'base_link', joints, tool=('tool0',) + previous, comment=comment)


def ur5e() -> str:
    """Return the UR5e's URDF, from :data:`UR5E`, its inertias and its ratings."""
    return dh_chain('ur5e', UR5E, UR5E_JOINTS, UR5E_LINKS, UR5E_TENSORS,
                    [(effort, UR5E_VELOCITY) for effort in UR5E_EFFORT],
                    (0.06, 0.05, 0.04, 0.035, 0.035, 0.03),
                    "UR5e from Universal Robots' published DH parameters, link masses, centres "
                    "of mass, inertias and joint ratings (ur_description's physical_parameters "
                    'and joint_limits of the ur5e); drawn as rods between its joints')


def shipped_texts() -> dict:
    """Return {name: URDF text} of every shipped description, from the models' defaults."""
    from ..parameters import defaults
    from ..models import cartpole as cartpole_model, pendulum as pendulum_model, two_link_arm
    arm_defaults = defaults(two_link_arm.PARAMS)
    return {
        'thesis_arm': arm(arm_defaults, 'thesis_arm'),
        'liu_arm': arm(dict(arm_defaults, model='p_vector'), 'liu_arm'),
        'cartpole': cartpole(defaults(cartpole_model.PARAMS)),
        'pendulum': pendulum(defaults(pendulum_model.PARAMS)),
        'ur5e': ur5e(),
    }


def write_shipped(directory: str) -> None:
    """Write every shipped description into ``directory``, replacing the files there."""
    from ..outputs import write_text
    for name, text in shipped_texts().items():
        write_text(os.path.join(directory, f'{name}.urdf'), text, force=True)
