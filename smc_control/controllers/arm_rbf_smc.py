"""
RBF network adaptive sliding mode control of the two-link arm (thesis eqs. 3.56 to 3.80).

With e = q_d - q and s = de + Lambda e (3.58), the arm obeys
H ds = -C s - tau + f + tau_d (3.60), where

    f(x) = H (ddq_d + Lambda de) + C (dq_d + Lambda e) + G + F

is treated as unknown and learned by a Gaussian RBF network,
f_hat = W^T h(x), over x = [e, de, q_d, dq_d, ddq_d] (3.61, 3.69).  The control
and adaptive laws are

    tau = f_hat + Kv s - v,   v = -(eps_N + b_d) sw(s)        (3.72, 3.74)
    dW/dt = Gamma h s^T                                       (3.78)

and with L = 1/2 s^T H s + 1/2 tr(W~^T Gamma^-1 W~) they give
dL/dt = -s^T Kv s + s^T (eps + tau_d + v) <= 0 (3.79 to 3.80), using the
skew symmetry of dH/dt - 2C.  W is integrated with the control period (Euler).

Out of the loop (``in_loop`` false, on the ROS graph while another controller
drives the arm) law 3.78 is paused: it assumes this controller closes the loop,
and run on another controller's trajectory its s does not respond to its
output, so W would drift.  Switched back in, the controller resumes from the
weights it had learned.

Centres.  The thesis warns that with unsuitable Gaussian parameters "the RBF
network is unavailable" (section 3.5).  With ``centres: reference`` (default)
the n nodes sit at [0, 0, q_d(t_j), dq_d(t_j), ddq_d(t_j)] for n times t_j
evenly spread over one period of the run's reference, so they cover exactly the
inputs the reference visits; with ``centres: diagonal`` they sit at
c_j [1, ..., 1] for c_j evenly spaced in [-centre_range, centre_range] (the
layout of the thesis's example).  With ``input_scaling: ranges`` every input
is divided by its range before the Gaussian: ``error_scale`` for e,
``error_rate_scale`` for de, and the reference's own amplitude for q_d, dq_d,
ddq_d, so ``width`` and the centres are in units of those ranges; ``none``
takes the inputs as they are.

Network.  ``shared`` (default) is the one network of 3.61 over the whole x, with
one output per joint; ``per_joint`` gives each joint i a network of its own over
z_i = [e_i, de_i, q_id, dq_id, ddq_id], f_hat_i = W_i^T h(z_i), adapted by
dW_i/dt = Gamma h(z_i) s_i: the variant of Liu's chap9_7 example.

Warm start.  ``save_weights`` writes the learned weights (with the layout they
belong to) to a new file when the run ends; ``weights_file`` starts a later run
from them instead of ``initial_weight``, so a controller swapped in mid-run
need not start cold.  A file saved for another layout is refused.
"""

import os
import sys

import numpy as np

from . import rbf_network, switching
from .base import PerJoint, SlidingModeController
from .rbf_network import RBFNetwork, reference_centres
from ..outputs import check_new, OutputError, WriteFailed
from ..parameters import gain, Param


def ideal_output(model, x: np.ndarray, reference, lam) -> np.ndarray:
    """
    Return f(x) of thesis 3.60 for the true plant ``model``: what f_hat approximates.

    f = H (ddq_d + Lambda de) + C (dq_d + Lambda e) + G + F, with e = q_d - q.
    Arrays may carry leading dimensions (e.g. one row per recorded sample).
    """
    n = model.n_joints
    q, dq = x[..., :n], x[..., n:]
    lam = np.asarray(lam, dtype=float)
    e = reference.position - q
    de = reference.velocity - dq
    mass = np.einsum('...ij,...j->...i', model.mass_matrix(q), reference.acceleration + lam * de)
    coriolis = np.einsum('...ij,...j->...i', model.coriolis(q, dq), reference.velocity + lam * e)
    return mass + coriolis + model.gravity(q) + model.friction(dq)


class ArmRBFSMC(PerJoint, SlidingModeController):
    """Adaptive sliding mode control with an RBF estimate of the arm dynamics."""

    name = 'rbf_smc'
    PARAMS = (
        gain('lambda', (5.0, 5.0), 'sliding surface slope Lambda per joint [1/s]',
             tune=(1.0, 30.0)),
        gain('kv', (50.0, 50.0), 'sliding variable feedback gain Kv per joint [N m s/rad]',
             tune=(1.0, 200.0)),
        gain('eps_n', 0.2, 'bound eps_N of the network approximation error [N m]'),
        gain('b_d', 0.1, 'bound b_d of the disturbance [N m]'),
        gain('gamma', 100.0, 'adaptation gain Gamma',
             tune=(1.0, 500.0)),
        Param('adapt', True, 'adapt the weights (false freezes them at their initial value)'),
        Param('network', 'shared', 'shared: one network over both joints (thesis 3.61); '
              'per_joint: one network per joint over [e_i, de_i, q_id, dq_id, ddq_id] '
              '(Liu chap9_7)', choices=('shared', 'per_joint'), read_only=True),
        Param('centres', 'reference', 'centre layout: reference or diagonal',
              choices=('reference', 'diagonal'), read_only=True),
        gain('centre_range', 1.0, 'diagonal centres are spaced evenly in +-centre_range '
             '(Liu chap9_7: 0.15)', low=1e-9, read_only=True),
        Param('input_scaling', 'ranges', 'ranges: divide every input by its range; none: '
              'raw inputs (Liu chap9_7)', choices=('ranges', 'none'), read_only=True),
        Param('n_nodes', 16, 'number of hidden nodes', low=1, high=1000, read_only=True),
        gain('width', 0.8, 'Gaussian width in normalized input units', low=1e-6,
             read_only=True),
        gain('error_scale', 1.0, 'range of e used to normalize it [rad]', low=1e-9,
             read_only=True),
        gain('error_rate_scale', 5.0, 'range of de used to normalize it [rad/s]', low=1e-9,
             read_only=True),
        gain('initial_weight', 0.0, 'initial value of every weight', low=None,
             read_only=True),
        Param('weights_file', '', 'start from the weights in this file, saved by '
              'save_weights of an earlier run with the same network', read_only=True),
        Param('save_weights', '', 'write the learned weights to this new file when the run '
              'ends', read_only=True),
    ) + switching.params(2)
    joint_signals = ('s', 'f_hat')
    other_signals = ('w_norm',)

    def __init__(self, model, dt, params=None, trajectory=None):
        """Build as every controller; refuse an existing ``save_weights`` file up front."""
        super().__init__(model, dt, params, trajectory)
        if self.params['save_weights']:
            check_new(self.params['save_weights'], 'file', force=None)

    def reset(self):
        """Place the centres and set the weights to their initial (or saved) values."""
        super().reset()
        n, joints = self.params['n_nodes'], self.n_joints
        per_joint = self.params['network'] == 'per_joint'
        amplitude = [np.ones(joints)] * 3
        if self.trajectory is not None:
            amplitude = [np.maximum(b, 1e-3) for b in self.trajectory.bounds()]
        # per joint i: [e_i, de_i, q_id, dq_id, ddq_id]
        scale = np.column_stack([np.full(joints, self.params['error_scale']),
                                 np.full(joints, self.params['error_rate_scale'])] + amplitude)
        if self.params['input_scaling'] == 'none':
            scale = np.ones_like(scale)
        # the shared network's input is [e, de, q_d, dq_d, ddq_d], joint by joint within each
        self.scale = scale if per_joint else scale.T.reshape(-1)
        if self.params['centres'] == 'reference' and self.trajectory is not None \
                and self.trajectory.kind == 'sine' and np.all(self.trajectory.omega > 0):
            period = 2.0 * np.pi / np.min(self.trajectory.omega)
            on_reference = reference_centres(self.trajectory, n, period)
            if per_joint:
                centres = np.stack([np.hstack((np.zeros((n, 2)), on_reference[:, i::joints]))
                                    for i in range(joints)]) / self.scale[:, None, :]
            else:
                centres = np.hstack((np.zeros((n, 2 * joints)), on_reference)) / self.scale
        else:
            spread = self.params['centre_range']
            centres = np.outer(np.linspace(-spread, spread, n),
                               np.ones(5 if per_joint else 5 * joints))
        self.network = RBFNetwork(centres, self.params['width'], joints,
                                  self.params['initial_weight'], per_output=per_joint)
        if self.params['weights_file']:
            self.network.initial_weight = rbf_network.load(
                self.params['weights_file'], self.network, scale=self.scale)
        self.network.reset()

    def close(self):
        """
        Write the learned weights to ``save_weights``, if set; say where if not there.

        The target was free when the run began; if a file of that name appeared
        since, the weights go to the first free ``NAME-1.npz``, ``NAME-2.npz`` ...
        beside it.  Where they cannot be written, one line says why: the run
        itself, and its bag, are kept either way.
        """
        target = self.params['save_weights']
        if not target:
            return
        stem, suffix = os.path.splitext(target)
        reason = f'{target} and {stem}-1{suffix} to {stem}-99{suffix} all exist'
        for attempt in range(100):
            path = target if attempt == 0 else f'{stem}-{attempt}{suffix}'
            try:
                rbf_network.save(path, self.network, scale=self.scale)
            except (OutputError, WriteFailed) as error:
                if os.path.lexists(path):
                    continue  # taken since the start: the next name
                reason = str(error)
                break
            if path != target:
                print(f'smc_control: {target} appeared during the run; the learned weights '
                      f'are in {path}', file=sys.stderr)
            return
        print(f'smc_control: the learned weights were not saved: {reason}', file=sys.stderr)

    def network_input(self, x, reference):
        """Return the scaled network input [e, de, q_d, dq_d, ddq_d] (3.61), e and de."""
        q, dq = x[..., :self.n_joints], x[..., self.n_joints:]
        e = reference.position - q
        de = reference.velocity - dq
        signals = np.broadcast_arrays(e, de, reference.position, reference.velocity,
                                      reference.acceleration)
        if self.params['network'] == 'per_joint':
            return np.stack(signals, axis=-1) / self.scale, e, de
        return np.concatenate(signals, axis=-1) / self.scale, e, de

    def update(self, t, x, reference):
        """Return tau = f_hat + Kv s - v and adapt the weights."""
        z, e, de = self.network_input(x, reference)
        s = de + self.gains('lambda') * e
        h = self.network.features(z)
        f_hat = self.network.output(h)
        robust = self.switching_term(s, self.gains('eps_n') + self.gains('b_d'))
        tau = f_hat + self.gains('kv') * s + robust
        if self.params['adapt'] and self.in_loop:
            gamma = self.gains('gamma')  # () or, in a batch, (B, 1): one value per member
            if self.network.per_output:
                gamma = gamma[..., None]
            self.network.adapt(self.dt * self.network.gradient(gamma * h, s))
        return tau, self.internals(s=s, f_hat=f_hat, w_norm=self.network.weight_norm())
