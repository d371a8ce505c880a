"""
Gaussian radial basis function network (thesis eqs. 3.67 to 3.69, 4.36 to 4.39).

    h_j(x) = exp(-||(x - c_j) / width||^2 / 2),    f_hat(x) = W^T h(x)

``width`` may be a scalar or one value per input, which is how inputs of very
different ranges (an error of 0.01 rad beside an acceleration of 10 rad/s^2)
share one network.  Liu's examples write exp(-||x - c||^2 / b^2): that is
``width`` = b / sqrt(2) here.  The weights carry any leading batch shape.

With ``per_output`` each output k has a network of its own over an input of
its own, f_hat_k = W[:, k]^T h(x_k) (one network per joint, as in Liu's
chap9_7): inputs then have shape (..., n_outputs, n_inputs).

Weights persist between runs in an ``.npz`` file (:func:`save`, :func:`load`)
that also holds the centres, widths and any layout arrays the caller names,
so that weights are only ever loaded into the network they were learned by.
"""

import os
from typing import Dict
import zipfile

import numpy as np

from ..inputs import NotARegularFile, open_regular
from ..outputs import OutputError, writing

#: largest weights file :func:`load` reads [bytes]
MAX_FILE_BYTES = 64 * 2**20
#: the most an .npy member's header (magic, version, dict, padding) takes here
NPY_HEADER_BYTES = 4096


class RBFNetwork:
    """A Gaussian RBF layer with a linear output layer of adjustable weights."""

    def __init__(self, centres: np.ndarray, width, n_outputs: int,
                 initial_weight=0.0, per_output: bool = False):
        """Store centres (n_nodes, n_inputs), widths and the initial weights."""
        self.centres = np.atleast_2d(np.asarray(centres, dtype=float))
        self.width = np.broadcast_to(np.asarray(width, dtype=float),
                                     self.centres.shape[-1:]).copy()
        if np.any(self.width <= 0):
            raise ValueError('RBF widths must be positive')
        self.n_outputs = n_outputs
        self.per_output = per_output
        self.initial_weight = np.asarray(initial_weight, dtype=float)
        self.weights = None

    @property
    def n_nodes(self) -> int:
        """Return the number of hidden nodes."""
        return self.centres.shape[-2]

    @property
    def shape(self) -> tuple:
        """Return the shape of one set of weights, (n_nodes, n_outputs)."""
        return (self.n_nodes, self.n_outputs)

    def reset(self, batch_shape=()) -> None:
        """Set every weight to its initial value."""
        self.weights = np.broadcast_to(self.initial_weight,
                                       tuple(batch_shape) + self.shape).copy()

    def features(self, x: np.ndarray) -> np.ndarray:
        """Return h(x), shape (..., n_nodes), for inputs of shape (..., n_inputs)."""
        scaled = (x[..., None, :] - self.centres) / self.width
        return np.exp(-0.5 * np.einsum('...ji,...ji->...j', scaled, scaled))

    def output(self, h: np.ndarray) -> np.ndarray:
        """Return W^T h, shape (..., n_outputs), creating batch weights on first use."""
        batch = h.shape[:-2] if self.per_output else h.shape[:-1]
        if self.weights is None or self.weights.shape[:-2] != batch:
            self.reset(batch)
        if self.per_output:
            return np.einsum('...kj,...jk->...k', h, self.weights)
        return np.einsum('...j,...jk->...k', h, self.weights)

    def gradient(self, h: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Return d(s . f_hat)/dW, the shape of the weights: h s^T, the direction of 3.78."""
        if self.per_output:
            return np.swapaxes(h, -1, -2) * s[..., None, :]
        return h[..., :, None] * s[..., None, :]

    def adapt(self, rate: np.ndarray) -> None:
        """Add ``rate`` (shape of the weights, already multiplied by dt) to the weights."""
        self.weights = self.weights + rate

    def weight_norm(self) -> np.ndarray:
        """Frobenius norm of the weights per batch member."""
        return np.sqrt(np.einsum('...jk,...jk->...', self.weights, self.weights))


def reference_centres(trajectory, n_nodes: int, period: float) -> np.ndarray:
    """
    Sample [q_d, dq_d, ddq_d] at ``n_nodes`` evenly spaced times over one period.

    Placing centres on the reference covers exactly the region the network's
    reference inputs visit, which is what the thesis's warning (section 3.5:
    with unsuitable centres "the RBF network is unavailable") asks for.
    Returns shape (n_nodes, 3 n_joints), all positions first.
    """
    times = np.arange(n_nodes) * period / n_nodes
    rows = []
    for t in times:
        point = trajectory(t)
        rows.append(np.concatenate((point.position, point.velocity, point.acceleration)))
    return np.array(rows)


def _layout(network: RBFNetwork, layout: dict) -> dict:
    arrays = {'centres': network.centres, 'width': network.width,
              'per_output': np.array(network.per_output)}
    arrays.update({name: np.asarray(value, dtype=float) for name, value in layout.items()})
    return arrays


def save(path: str, network: RBFNetwork, **layout) -> str:
    """
    Write the network's weights and layout to the new file ``path`` (never replaced).

    ``layout`` names further arrays that must match on :func:`load` (input
    scales, say).  Only one set of weights (no batch) can be saved.
    """
    if network.weights is None or network.weights.shape != network.shape:
        raise ValueError('only the weights of a single run (no batch) can be saved')
    with writing(path, 'file', force=None) as temporary:
        with open(temporary, 'wb') as handle:
            np.savez(handle, weights=network.weights, **_layout(network, layout))
    return path


def _read_members(handle, counts: Dict[str, int], refuse) -> Dict[str, np.ndarray]:
    """
    Read the arrays named in ``counts`` from an .npz archive, and nothing else.

    Each member's declared size is checked against what ``counts`` elements
    can take before a byte of it is inflated: a small archive that inflates
    to gigabytes is refused, and members the loader does not use stay unread.
    """
    with zipfile.ZipFile(handle) as archive:
        members = {info.filename[:-len('.npy')]: info for info in archive.infolist()
                   if info.filename.endswith('.npy')}
        missing = sorted(set(counts) - set(members))
        if missing:
            raise refuse(f'not a weights file (no {", ".join(missing)})')
        stored = {}
        for name, count in counts.items():
            info = members[name]
            bound = 8 * count + NPY_HEADER_BYTES
            if info.file_size > bound:
                raise refuse(f'member {name} declares {info.file_size} bytes; its {count} '
                             f'values take at most {bound}')
            with archive.open(info) as member:
                stored[name] = np.lib.format.read_array(member, allow_pickle=False)
    return stored


def load(path: str, network: RBFNetwork, **layout) -> np.ndarray:
    """
    Read weights saved by :func:`save` for this very network; return them.

    Raises OutputError (one line) if the file cannot be read, is not a weights
    file, was saved for another layout (centres, widths, ``layout``) or holds
    non-finite weights.
    """
    def refuse(reason):
        return OutputError(f'weights file {path}: {reason}')
    expected = _layout(network, layout)
    counts = {name: value.size for name, value in expected.items()}
    counts['weights'] = int(np.prod(network.shape))
    try:
        with open_regular(path) as handle:
            size = os.fstat(handle.fileno()).st_size
            if size > MAX_FILE_BYTES:
                raise refuse(f'{size} bytes; at most {MAX_FILE_BYTES} are read')
            stored = _read_members(handle, counts, refuse)
    except OutputError:
        raise
    except NotARegularFile as error:
        raise OutputError(f'weights file {error}') from None
    except OSError as error:
        raise refuse(error.strerror or str(error)) from None
    except Exception as error:  # zipfile, format and pickle errors of a file that is not ours
        raise refuse(f'not a weights file ({type(error).__name__})') from None
    for name, value in expected.items():
        have = stored[name]
        if have.shape != value.shape or have.dtype.kind not in 'fb' or not np.allclose(
                have.astype(float), value.astype(float), rtol=1e-12, atol=0.0):
            raise refuse(f'saved for another network ({name} differs: shape '
                         f'{have.shape} against {value.shape} here)')
    weights = stored['weights']
    if weights.shape != network.shape or weights.dtype.kind != 'f':
        raise refuse(f'weights of shape {weights.shape}; this network has {network.shape}')
    if not np.all(np.isfinite(weights)):
        raise refuse('non-finite weights')
    return weights.astype(float)
