"""The compiled loop's parameter rows: what a model or a reference packs for it."""

import numpy as np


def rows(*columns) -> np.ndarray:
    """
    Return ``columns`` side by side, one row per member: a 2-D float array.

    Each column is a number, the same for every row, or an array of one
    value per member (or per joint); they broadcast against each other.
    """
    shape = np.broadcast(*columns).shape
    if not shape:  # numbers only: one row, the common case, built at once
        return np.array([columns], dtype=float)
    packed = np.empty(shape + (len(columns),))
    for index, column in enumerate(columns):
        packed[..., index] = column
    return packed.reshape(-1, len(columns))
