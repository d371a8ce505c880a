"""
Gaussian radial basis function network (thesis eqs. 3.67 to 3.69, 4.36 to 4.39).

    h_j(x) = exp(-||(x - c_j) / width||^2 / 2),    f_hat(x) = W^T h(x)

``width`` may be a scalar or one value per input, which is how inputs of very
different ranges (an error of 0.01 rad beside an acceleration of 10 rad/s^2)
share one network.  The weights carry any leading batch shape.
"""

import numpy as np


class RBFNetwork:
    """A Gaussian RBF layer with a linear output layer of adjustable weights."""

    def __init__(self, centres: np.ndarray, width, n_outputs: int,
                 initial_weight: float = 0.0):
        """Store centres (n_nodes, n_inputs), widths and the initial weight value."""
        self.centres = np.atleast_2d(np.asarray(centres, dtype=float))
        self.width = np.broadcast_to(np.asarray(width, dtype=float),
                                     (self.centres.shape[1],)).copy()
        if np.any(self.width <= 0):
            raise ValueError('RBF widths must be positive')
        self.n_outputs = n_outputs
        self.initial_weight = initial_weight
        self.weights = None

    @property
    def n_nodes(self) -> int:
        """Return the number of hidden nodes."""
        return self.centres.shape[0]

    def reset(self, batch_shape=()) -> None:
        """Set every weight to the initial value."""
        self.weights = np.full(tuple(batch_shape) + (self.n_nodes, self.n_outputs),
                               float(self.initial_weight))

    def features(self, x: np.ndarray) -> np.ndarray:
        """Return h(x), shape (..., n_nodes), for inputs of shape (..., n_inputs)."""
        scaled = (x[..., None, :] - self.centres) / self.width
        return np.exp(-0.5 * np.einsum('...ji,...ji->...j', scaled, scaled))

    def output(self, h: np.ndarray) -> np.ndarray:
        """Return W^T h, shape (..., n_outputs), creating batch weights on first use."""
        if self.weights is None or self.weights.shape[:-2] != h.shape[:-1]:
            self.reset(h.shape[:-1])
        return np.einsum('...j,...jk->...k', h, self.weights)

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
    """
    times = np.arange(n_nodes) * period / n_nodes
    rows = []
    for t in times:
        point = trajectory(t)
        rows.append(np.concatenate((point.position, point.velocity, point.acceleration)))
    return np.array(rows)
