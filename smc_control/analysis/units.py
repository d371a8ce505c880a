"""
Units of the recorded signals and of the metrics computed on them.

A joint's position is in rad (revolute) or m (the cart); efforts in N m (the
arm's torques) or N (a cart force).  A metric's unit is written in terms of its
signal's unit ``u``: the RMSE of a position in rad is in rad, its ISE in
rad^2 s.
"""

from ..systems import System, SYSTEMS

#: from the systems' descriptors (a URDF arm's own joints: pass its resolved System)
JOINT_UNITS = {joint: unit for system in SYSTEMS.values() for joint, unit in system.units.items()}
EFFORT_UNITS = {name: system.effort_unit for name, system in SYSTEMS.items()}


def _descriptor(system):
    """Return the System for a System, a system name or None."""
    return system if isinstance(system, System) else SYSTEMS.get(system)


def effort_unit(system) -> str:
    """Return the unit of ``system``'s efforts (a System or a name; '' if unknown)."""
    descriptor = _descriptor(system)
    return descriptor.effort_unit if descriptor is not None else ''


#: unit of each metric, ``u`` standing for the unit of the signal it is taken of
METRIC_UNITS = {
    'rmse': 'u', 'max_abs_error': 'u', 'iae': 'u s', 'ise': 'u^2 s', 'itae': 'u s^2',
    'steady_state_error': 'u', 'settling_time': 's', 'delay_time': 's', 'rise_time': 's',
    'peak_time': 's', 'overshoot_pct': '%', 'effort_rms': 'u', 'effort_peak': 'u',
    'effort_min': 'u', 'effort_max': 'u', 'effort_energy': 'u^2 s', 'chattering': 'u/s',
    'hf_share': '1',
}

#: the metric each summary-table label names ('joint1 RMSE', 'u0 peak': after the subject)
LABEL_METRICS = {'RMSE': 'rmse', 'max abs error': 'max_abs_error', 'ITAE': 'itae',
                 'RMS': 'effort_rms', 'peak': 'effort_peak', 'chattering': 'chattering'}


def input_names(run) -> tuple:
    """Name a recorded run's inputs: its system's (one cart force), else a torque per joint."""
    if run.descriptor is not None:
        return run.descriptor.inputs
    return tuple(f'torque {joint}' for joint in run.joint_names)


def labelled(label: str, system) -> str:
    """
    Return a summary label with its unit, e.g. 'u0 chattering [N m/s]' for the arm.

    ``system`` is a System (a URDF arm's, resolved for its plant) or a system name.
    """
    subject, _, name = label.partition(' ')
    if name not in LABEL_METRICS:
        return label
    # the subject is an input (u0, u1...) or a joint: u is its unit
    base = effort_unit(system) if subject[:1] == 'u' and subject[1:].isdigit() \
        else joint_unit(subject, system)
    return f'{label} [{METRIC_UNITS[LABEL_METRICS[name]].replace("u", base)}]' if base \
        else label


def joint_unit(joint: str, system=None) -> str:
    """Return the unit of ``joint``'s position, from ``system`` if given ('' if unknown)."""
    descriptor = _descriptor(system)
    units = descriptor.units if descriptor is not None else JOINT_UNITS
    return units.get(joint, JOINT_UNITS.get(joint, ''))


def metric_header(metric: str) -> str:
    """Return ``metric`` with its unit in terms of the row's unit u, e.g. 'ise [u^2 s]'."""
    return f'{metric} [{METRIC_UNITS[metric]}]' if metric in METRIC_UNITS else metric
