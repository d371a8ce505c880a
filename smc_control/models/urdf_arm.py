"""
Any fixed-base serial arm from its URDF, through Pinocchio.

The arm obeys the n-joint form of thesis 3.81,

    M(q) ddq + C(q, dq) dq + g(q) = tau - F(dq) - tau_d,

with M, C and g computed by Pinocchio from the URDF's inertias: the forward
dynamics by the articulated-body algorithm (ABA), the inverse dynamics
M ddq + C dq + g by RNEA, M by CRBA and C by Pinocchio's Coriolis matrix (with
dM/dt - 2C skew, as the controllers' Lyapunov arguments assume).  F is the
URDF's viscous ``<dynamics damping>`` (part of the model, kept in the
nominal one) plus a Coulomb friction c sgn(dq) (the URDF's
``<dynamics friction>``, plus ``friction_coeff`` when ``friction`` is set),
and tau_d = a sin t on every joint as in 3.85; the nominal model the
controllers use drops both, as the analytic arm's does.

Files are validated before Pinocchio reads them (urdfdom skips what it cannot
parse with a message and goes on): only revolute, prismatic and fixed joints,
finite non-negative masses and finite inertias, one serial chain, no DTD.
``g``, ``mass_scale``, ``friction_coeff`` and ``disturbance_amplitude`` may be
arrays of shape (B,): every method then evaluates B arms on states of shape
(B, 2 n), one Pinocchio model per member.  The compiled loop's form of the
arm (``compiled_params``, :func:`accelerations_into` and
:func:`inverse_dynamics_into`) calls the same Pinocchio functions through
``pinocchio_bridge`` and gives the same numbers.
"""

import contextlib
from dataclasses import dataclass
import functools
import math
import os
import sys
import tempfile
from typing import Tuple
import xml.etree.ElementTree as ElementTree

import numpy as np

from . import pinocchio_bridge
from ..descriptions import path_of, shipped
from ..inputs import check_regular, NotARegularFile, open_regular
from ..parameters import Param

#: a description larger than this is refused before it is parsed [bytes]
MAX_BYTES = 16 * 2 ** 20
#: the most a description may have before a model of it is built
MAX_JOINTS, MAX_LINKS = 32, 128
MOVABLE = ('revolute', 'prismatic')

PARAMS = (
    Param('urdf', 'thesis_arm', 'robot description: a .urdf file or a shipped name ('
          + ', '.join(shipped()) + ')', read_only=True),
    Param('g', 9.8, 'gravitational acceleration along -z [m/s^2]', low=0.0),
    Param('mass_scale', 1.0, 'every link mass and inertia times this (payload or model '
          'error; the nominal model keeps 1)', low=1e-6, high=1e6),
    Param('friction', False, 'add Coulomb friction friction_coeff sgn(dq) on every joint'),
    Param('friction_coeff', 0.02, 'Coulomb friction per joint [N m or N]', low=0.0),
    Param('disturbance', False, 'apply tau_d = disturbance_amplitude sin t on every joint '
          '(thesis 3.85)'),
    Param('disturbance_amplitude', 0.2, 'disturbance amplitude [N m or N]', low=0.0),
)


@dataclass(frozen=True)
class Description:
    """A validated URDF: its text, its movable joints and their dynamics attributes."""

    name: str
    text: str
    joint_names: Tuple[str, ...]
    joint_kinds: Tuple[str, ...]
    damping: Tuple[float, ...]
    friction: Tuple[float, ...]
    #: each joint's <limit effort> (inf where the file gives none, or 0 as urdfdom reads a
    #: missing one)
    effort_limits: Tuple[float, ...] = ()

    @property
    def n_joints(self) -> int:
        """Return the number of movable joints."""
        return len(self.joint_names)

    def pinocchio_model(self, g: float = 9.8, mass_scale: float = 1.0):
        """Return a new Pinocchio model of this description under gravity g, inertias scaled."""
        import pinocchio
        model = pinocchio.buildModelFromXML(self.text)
        model.gravity.linear = np.array([0.0, 0.0, -float(g)])
        if mass_scale != 1.0:
            for i, inertia in enumerate(model.inertias):
                model.inertias[i] = pinocchio.Inertia(inertia.mass * mass_scale, inertia.lever,
                                                      inertia.inertia * mass_scale)
        return model


def _number(element, attribute: str, where: str, default: float = None) -> float:
    text = element.get(attribute)
    if text is None and default is not None:
        return default
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(f'{where}: {attribute} must be a number, got {text!r}') from None
    if not math.isfinite(value):
        raise ValueError(f'{where}: {attribute} must be finite, got {text!r}')
    return value


def check_inertia(where: str, ixx, ixy, ixz, iyy, iyz, izz) -> None:
    """
    Raise ValueError unless the tensor is one a rigid body can have.

    Its principal moments must be >= 0 (zero: a point mass) and each at most the
    sum of the other two (the triangle inequality of a body's mass distribution).
    The mass matrix at one pose does not show a bad link: at another it can.
    """
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)
    moments = np.linalg.eigvalsh(tensor)
    tolerance = 1e-9 * max(1.0, float(np.max(np.abs(moments))))
    if moments[0] < -tolerance:
        raise ValueError(f'{where}: its inertia tensor has a negative principal moment '
                         f'({moments[0]:.6g} kg m^2); no body has one')
    if moments[2] > moments[0] + moments[1] + tolerance:
        raise ValueError(f'{where}: its principal moments {moments[0]:.6g}, {moments[1]:.6g}, '
                         f'{moments[2]:.6g} kg m^2 break the triangle inequality (the largest '
                         'must not exceed the sum of the others)')


def parse(text: str, name: str) -> Description:
    """Validate URDF ``text`` as a fixed-base serial arm; raise ValueError (one line) if not."""
    if '<!DOCTYPE' in text or '<!ENTITY' in text:
        raise ValueError(f'{name}: a URDF needs no DTD or entities; refused')
    try:
        robot = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise ValueError(f'{name} is not valid XML: {error}') from None
    if robot.tag != 'robot':
        raise ValueError(f'{name}: the root element must be <robot>, got <{robot.tag}>')
    links, all_joints = robot.findall('link'), robot.findall('joint')
    movable = sum(joint.get('type') in MOVABLE for joint in all_joints)
    if movable > MAX_JOINTS or len(links) > MAX_LINKS or len(all_joints) >= MAX_LINKS:
        raise ValueError(f'{name}: {movable} movable joints and {len(links)} links; at most '
                         f'{MAX_JOINTS} movable joints and {MAX_LINKS} links are built (the '
                         'memory and time a model takes grow with each)')
    for link in links:
        inertial = link.find('inertial')
        if inertial is None:
            continue
        where = f'{name}: link {link.get("name")!r}'
        mass = inertial.find('mass')
        if mass is None or _number(mass, 'value', where) < 0.0:
            raise ValueError(f'{where}: needs a <mass value> >= 0')
        inertia = inertial.find('inertia')
        if inertia is None:
            raise ValueError(f'{where}: needs an <inertia>')
        check_inertia(where, *(_number(inertia, attribute, where)
                               for attribute in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')))
    joints, children = [], {}
    for joint in robot.findall('joint'):
        kind, joint_name = joint.get('type'), joint.get('name')
        if kind not in MOVABLE + ('fixed',):
            raise ValueError(f'{name}: joint {joint_name!r} is {kind}; only revolute, prismatic '
                             'and fixed joints make a fixed-base arm of one coordinate each')
        parent, child = joint.find('parent'), joint.find('child')
        if parent is None or child is None:
            raise ValueError(f'{name}: joint {joint_name!r} needs a parent and a child link')
        children.setdefault(parent.get('link'), []).append(child.get('link'))
        if kind in MOVABLE:
            dynamics = joint.find('dynamics')
            where = f'{name}: joint {joint_name!r}'
            damping = friction = 0.0
            if dynamics is not None:
                damping = _number(dynamics, 'damping', where, 0.0)
                friction = _number(dynamics, 'friction', where, 0.0)
            if damping < 0.0 or friction < 0.0:
                raise ValueError(f'{where}: damping and friction must be >= 0')
            limit = joint.find('limit')
            effort = math.inf if limit is None else _number(limit, 'effort', where, math.inf)
            if effort < 0.0:
                raise ValueError(f'{where}: its effort limit must be >= 0')
            joints.append((joint_name, kind, damping, friction, effort or math.inf))
    if not joints:
        raise ValueError(f'{name}: no revolute or prismatic joint to control')
    if any(len(links) > 1 for links in children.values()):
        raise ValueError(f'{name}: a link has more than one child; only serial chains are '
                         'supported')
    names, kinds, damping, friction, efforts = zip(*joints)
    if len(set(names)) != len(names):
        raise ValueError(f'{name}: a joint name is used twice')
    description = Description(name, text, names, kinds, damping, friction, efforts)
    with _native_stderr() as said:  # urdfdom prints its reasons to stderr itself
        try:
            model = description.pinocchio_model()
        except (RuntimeError, ValueError) as error:
            problem = error
        else:
            problem = None
    if problem is not None:
        reason = ' '.join(said[:1]) or str(problem)
        raise ValueError(f'{name}: Pinocchio cannot build it: {reason}') from None
    if tuple(model.names)[1:] != names or model.nq != model.nv:
        raise ValueError(f'{name}: Pinocchio orders the joints {tuple(model.names)[1:]}; '
                         'expected one serial chain')
    inertia = _crba(model, model.createData(), np.zeros(model.nq))
    if not np.all(np.linalg.eigvalsh(inertia) > 0.0):
        raise ValueError(f'{name}: the joint-space inertia is singular (a joint moves no mass)')
    return description


@contextlib.contextmanager
def _native_stderr():
    """
    Capture what native code writes to file descriptor 2 inside the block.

    Yields the list that, once the block is left, holds the captured lines that
    say something (urdfdom's "Error: ..." and the like), so that a refusal is
    one line instead of a C++ library's lines followed by ours.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        lines = []
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read(65536).decode('utf-8', 'replace')
            lines += [' '.join(line.split()).removeprefix('Error: ').strip()
                      for line in text.splitlines()
                      if line.strip() and not line.strip().startswith('at line')]


def _crba(model, data, q: np.ndarray) -> np.ndarray:
    """Return M(q) by CRBA, symmetric (Pinocchio fills the upper triangle)."""
    import pinocchio
    upper = pinocchio.crba(model, data, q)
    return np.triu(upper) + np.triu(upper, 1).T


@functools.lru_cache(maxsize=16)
def _load_file(path: str, mtime_ns: int, size: int) -> Description:
    if size > MAX_BYTES:
        raise ValueError(f'{path} is {size} bytes; robot descriptions over {MAX_BYTES} are '
                         'refused')
    try:
        with open_regular(path) as stream:
            data = stream.read(MAX_BYTES + 1)
    except OSError as error:
        raise ValueError(f'cannot read robot description {path}: {error.strerror}') from None
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError:
        raise ValueError(f'{path} is not UTF-8 text') from None
    return parse(text, path)


def load(urdf: str) -> Description:
    """Return the validated description of a shipped name or a .urdf path."""
    path = path_of(urdf)
    try:
        status = check_regular(path)
    except OSError as error:
        raise ValueError(f'cannot read robot description {path}: {error.strerror}') from None
    except NotARegularFile as error:
        raise ValueError(f'robot description {error}') from None
    return _load_file(os.path.abspath(path), status.st_mtime_ns, status.st_size)


class UrdfArm:
    """The arm of a URDF; state x = [q, dq] (2 n), input tau (n): torques or forces."""

    def __init__(self, description: Description, g=9.8, mass_scale=1.0, friction_coeff=0.0,
                 disturbance_amplitude=0.0, coulomb: bool = True):
        """Build one Pinocchio model, or one per member when g or mass_scale are arrays."""
        import pinocchio
        self._pinocchio = pinocchio  # imported once the model is built, not at package import
        self.description = description
        self.joint_names = description.joint_names
        self.n_joints = description.n_joints
        self.damping = np.array(description.damping)
        #: each joint's rated effort from its <limit effort>: the plant saturates there
        self.effort_limits = np.array(description.effort_limits or (np.inf,) * self.n_joints)
        self.coulomb = (np.array(description.friction) if coulomb else 0.0) \
            + np.asarray(friction_coeff, dtype=float)[..., None]
        self.disturbance_amplitude = np.asarray(disturbance_amplitude, dtype=float)
        g_values, scales = (np.ravel(v) for v in np.broadcast_arrays(
            np.asarray(g, dtype=float), np.asarray(mass_scale, dtype=float)))
        self.models = [description.pinocchio_model(gi, si) for gi, si in zip(g_values, scales)]
        self.datas = [model.createData() for model in self.models]
        #: the Pinocchio bridge's copies of the models, one per member, made for the compiled
        #: loop (``compiled_params``) and alive as long as this arm
        self.bridged = []
        self._has_damping = bool(np.any(self.damping))
        self._has_coulomb = bool(np.any(self.coulomb))
        self._has_disturbance = bool(np.any(self.disturbance_amplitude))

    @classmethod
    def from_params(cls, params: dict, nominal: bool = False) -> 'UrdfArm':
        """Build from the ``PARAMS`` dict; ``nominal`` keeps only what the URDF's model knows."""
        description = load(params['urdf'])
        if nominal:
            return cls(description, params['g'], coulomb=False)
        friction = params['friction_coeff'] if params['friction'] else 0.0
        disturbance = params['disturbance_amplitude'] if params['disturbance'] else 0.0
        return cls(description, params['g'], params['mass_scale'], friction, disturbance)

    def _each(self, function, *arrays, out_shape=()):
        """Apply a Pinocchio function per member (leading dims), member k on model k."""
        first = arrays[0]
        if first.ndim == 1:
            return function(self.models[0], self.datas[0], *arrays)
        lead = first.shape[:-1]
        flat = [np.ascontiguousarray(np.broadcast_to(a, lead + a.shape[-1:]))
                .reshape(-1, a.shape[-1]) for a in arrays]
        size = flat[0].shape[0]
        if len(self.models) not in (1, size):
            raise ValueError(f'{len(self.models)} models for {size} states')
        result = np.empty((size,) + (out_shape or (self.n_joints,)))
        for k in range(size):
            m = 0 if len(self.models) == 1 else k
            result[k] = function(self.models[m], self.datas[m], *(a[k] for a in flat))
        return result.reshape(lead + result.shape[1:])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) by CRBA."""
        return self._each(_crba, np.asarray(q, dtype=float),
                          out_shape=(self.n_joints, self.n_joints))

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Pinocchio's Coriolis matrix C(q, dq), with dM/dt - 2C skew."""
        def coriolis(model, data, qk, vk):
            return self._pinocchio.computeCoriolisMatrix(model, data, qk, vk).copy()
        return self._each(coriolis, np.asarray(q, dtype=float), np.asarray(dq, dtype=float),
                          out_shape=(self.n_joints, self.n_joints))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalized gravity g(q)."""
        gravity = self._pinocchio.computeGeneralizedGravity
        return self._each(lambda m, d, qk: gravity(m, d, qk).copy(), np.asarray(q, dtype=float))

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """F(dq) = damping dq + c sgn(dq)."""
        return self.damping * dq + self.coulomb * np.sign(dq)

    def disturbance(self, t: float) -> np.ndarray:
        """External disturbance tau_d(t) = a sin t on every joint (thesis 3.85)."""
        return np.multiply.outer(self.disturbance_amplitude * np.sin(t), np.ones(self.n_joints))

    def _resisting(self, t, dq) -> np.ndarray:
        """Return F(dq) + tau_d(t), skipping the terms this arm does not have."""
        total = self.friction(dq) if self._has_damping or self._has_coulomb else 0.0
        if self._has_disturbance:
            total = total + self.disturbance(t)
        return total

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return dx/dt = [dq, ABA(q, dq, tau - F - tau_d)] for x = [q, dq]."""
        n = self.n_joints
        q, dq = x[..., :n], x[..., n:]
        tau = np.asarray(u, dtype=float) - self._resisting(t, dq)
        if x.ndim == 1 and np.ndim(tau) == 1:
            ddq = self._pinocchio.aba(self.models[0], self.datas[0], q, dq, tau)
        else:
            ddq = self._each(self._pinocchio.aba, q, dq, tau)
        return np.concatenate((dq, ddq), axis=-1)

    def derivative_floats(self, t: float, x: list, u: list) -> list:
        """Do what :meth:`derivative` does for one state and input held in lists of floats."""
        n = self.n_joints
        velocity = x[n:]
        dq = np.array(velocity)
        tau = np.array(u)
        if self._has_damping or self._has_coulomb or self._has_disturbance:
            tau = tau - self._resisting(t, dq)
        ddq = self._pinocchio.aba(self.models[0], self.datas[0], np.array(x[:n]), dq, tau)
        return velocity + ddq.tolist()

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Return M ddq + C dq + g (RNEA) plus the damping the URDF declares (no Coulomb)."""
        q, dq, ddq = (np.asarray(v, dtype=float) for v in (q, dq, ddq))
        if q.ndim == 1 and dq.ndim == 1 and ddq.ndim == 1:
            tau = self._pinocchio.rnea(self.models[0], self.datas[0], q, dq, ddq).copy()
        else:
            tau = self._each(self._pinocchio.rnea, q, dq, ddq)
        return tau + self.damping * dq if self._has_damping else tau

    def compiled_params(self, members: int = 1):
        """
        Return the arm as the compiled loop reads it, a row a member; None without the bridge.

        Columns: the bridge's ABA and RNEA (addresses), the member's arm (a
        handle: a model and data of its own, so members can run in parallel
        threads), n, whether there is friction, disturbance (on, amplitude),
        whether there is damping, then damping (n) and Coulomb friction (n).
        """
        if len(self.models) not in (1, members) or pinocchio_bridge.library() is None:
            return None
        if len(self.bridged) != members:
            models = self.models * members if len(self.models) == 1 else self.models
            self.bridged = [pinocchio_bridge.NativeArm(model) for model in models]
        n = self.n_joints
        coulomb = np.broadcast_to(self.coulomb, (members, n))
        amplitude = np.broadcast_to(self.disturbance_amplitude, (members,))
        friction = float(self._has_damping or self._has_coulomb)
        return np.array([[arm.aba, arm.rnea, float(arm.handle), n, friction,
                          float(self._has_disturbance), amplitude[b], float(self._has_damping),
                          *self.damping, *coulomb[b]] for b, arm in enumerate(self.bridged)])


def accelerations_into(t, x, u, p, out):
    """
    Write dx/dt = [dq, ABA(q, dq, tau - F - tau_d)] into out (3.81), as ``UrdfArm.derivative``.

    p is a row of ``UrdfArm.compiled_params``: the compiled loop's form of the
    arm, with the terms evaluated in the order the numpy loop evaluates them.
    """
    n = int(p[3])
    friction, disturbance = p[4] != 0.0, p[5] != 0.0
    load = p[6] * math.sin(t) if disturbance else 0.0
    for i in range(n):
        dq = x[n + i]
        out[i] = dq
        total = 0.0
        if friction:
            total = p[8 + i] * dq + p[8 + n + i] * np.sign(dq)
        if disturbance:
            total = total + load
        out[n + i] = u[i] - total
    pinocchio_bridge.call(p[0], p[2], x[:n], x[n:], out[n:], out[n:])


def inverse_dynamics_into(x, acc, p, u):
    """Write M(q) acc + C dq + g(q) (RNEA) plus the URDF's damping into u, as the method does."""
    n = int(p[3])
    pinocchio_bridge.call(p[1], p[2], x[:n], x[n:], acc, u)
    if p[7] != 0.0:
        for i in range(n):
            u[i] = u[i] + p[8 + i] * x[n + i]
