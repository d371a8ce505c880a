"""
Robot descriptions (URDF) shipped with the package, found by name.

``thesis_arm`` (the point-mass arm of thesis 3.55), ``liu_arm`` (the p-vector
arm of 3.85), ``cartpole`` and ``pendulum`` are written from the analytic
models' parameters by :mod:`.generate`; ``ur5e`` from Universal Robots'
published kinematic and inertial data.  ``make config`` rewrites them
(:func:`.generate.write_shipped`) and a test keeps the files equal to what
the generator writes.
"""

import os

DIRECTORY = os.path.dirname(os.path.abspath(__file__))


def shipped() -> tuple:
    """Return the names of the shipped descriptions."""
    return tuple(sorted(name[:-5] for name in os.listdir(DIRECTORY) if name.endswith('.urdf')))


def path_of(name_or_path: str) -> str:
    """Return the file of a shipped description's name, or the path it is given."""
    if os.sep not in name_or_path and not name_or_path.endswith('.urdf'):
        candidate = os.path.join(DIRECTORY, name_or_path + '.urdf')
        if os.path.exists(candidate):
            return candidate
        raise ValueError(f'no shipped robot description {name_or_path!r}; shipped: '
                         f'{", ".join(shipped())}, or give a path to a .urdf file')
    return name_or_path
