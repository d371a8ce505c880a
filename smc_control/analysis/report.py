"""
Analysis of one recorded run: segments, metrics, and their table, JSON and CSV forms.

A run is split into segments at controller switches (the recorded
``/<plant>/active_controller`` messages).  For each segment and joint the
report holds the tracking metrics (``metrics.tracking_metrics``; the settling
band is 2 % of the segment's largest |reference|, at least 1e-6), the
thesis's response figures for the actual and the desired signal
(``response``), and per input the control metrics (the high-frequency share
above ``cutoff_hz``, 50 Hz by default).  RBF controllers also get the RMS
approximation error of their estimate against the true function computed
from the recorded states with the plant model of ``/run_config``; ROS runs
also get command latency percentiles and late, missing and rejected counts
from ``/<plant>/loop_stats``.

JSON layout (stable; ``schema`` is bumped on any change)::

    {"schema": 6, "bag": str, "system": str|null, "joints": [str],
     "evaluation": "sampled"|"continuous",
     "definitions": {name: text},
     "segments": [{"controller": str, "t_start": s, "t_end": s,
                   "joints": {joint: {"tracking": {...}, "response":
                              {"actual": {...}, "desired": {...}}}},
                   "effort": {"u0": {...}, ...},
                   "approximation": {name: {"rmse": x, "reference_rms": x}} | null,
                   "loop": {"latency_ms": {"p50", "p90", "p99", "max"}, "fresh_fraction",
                            "late", "missing", "rejected",
                            "extra": int|null, "namesakes": int|null} | null,
                   "holes": {"steps": int, "missing": {topic: int}, "complete": bool}
                            | null,
                   "parameter_changes": [{"t": s, "node": str, "name": str,
                                          "value": any}]}]}

Schema 2 added ``extra`` (valid commands beyond one a step from the active
controller: another plant of the same name or a second publisher) and
``namesakes`` (the most nodes of the plant's name seen on the domain); both
are null for bags recorded before them.  Schema 3 added ``holes``: the steps
of the segment (from its first to its last state, at the run's rate) and,
per topic with one message a step, how many of them the bag lacks; where
any is missing the text report says that the segment's metrics were
computed over holes.  It is null when the bag does not give the rate.
Each input's effort metrics also hold ``effort_limit`` (the run's, or the
input's rating from its description where lower) and ``time_at_limit`` [s].
Schema 5 added ``evaluation``: ``sampled`` (the law held over each control
period, every run but these) or ``continuous`` (evaluated at every RK4 stage,
``simulate --continuous``; its effort samples are the law at each period's
start).  Schema 6 added ``parameter_changes``: each change of a loop node's
parameters a ROS run recorded (``/parameter_events``) within the segment: a package
controller's at the state it applies from, another node's at the step the plant
received it (value null: deleted); offline runs have none.
"""

import csv
import io
import json
import math
from typing import List, Optional

import numpy as np

from . import metrics, response
from .units import effort_unit, input_names, joint_unit, metric_header
from .. import safe_yaml
from ..bag.contract import CONTINUOUS
from ..bag.reader import RunData
from ..outputs import json_safe

SCHEMA = 6
DEFINITIONS = {
    'rmse': 'sqrt(1/T integral e^2 dt), e = desired - actual',
    'iae / ise / itae': 'integral of |e|, e^2, (t - t0)|e| over the segment',
    'steady_state_error': 'mean |e| over the last 10 % of the segment',
    'settling_time': 'time from segment start after which |e| stays within the band '
                     '(2 % of the largest |reference|)',
    'delay/rise/peak/overshoot/settling (response)': response.__doc__.split('\n\n')[1].strip(),
    'undefined (response)': next(paragraph.strip() for paragraph in response.__doc__.split(
        '\n\n') if paragraph.startswith('A figure is given only')),
    'chattering': 'total variation of u per second, sum |u[k+1] - u[k]| / T',
    'hf_share': 'share of the power of u - mean(u) above the cutoff frequency',
}


def segments_of(run: RunData) -> List[tuple]:
    """Return [(controller, t_start, t_end)] split at the recorded switches."""
    end = float(run.time[-1])
    switches = [(t, name) for t, name in run.switches if t <= end]
    if not switches:
        name = next(iter(run.commands), 'unknown') if len(run.commands) == 1 else 'unknown'
        switches = [(float(run.time[0]), name)]
    out = []
    for i, (t, name) in enumerate(switches):
        stop = switches[i + 1][0] if i + 1 < len(switches) else math.inf
        out.append((name, max(t, float(run.time[0])), stop))
    return [(n, a, b) for n, a, b in out if np.any((run.time >= a) & (run.time < b))]


def true_functions(run: RunData, controller: str, mask) -> Optional[dict]:
    """
    Return the true functions an RBF controller estimates, from the recorded states.

    Arm ``rbf_smc``: {'f': f(x) of thesis 3.60, shape (N, 2)}; pendulum
    ``rbf_smc``: {'f': f(x), 'g': g(x)} of thesis 4.2.  None when the bag has
    no /run_config (so the plant model is unknown) or the controller has none.
    """
    state = run.states.get(controller)
    cfg = recorded_config(run, controller) if state is not None else None
    if cfg is None:
        return None
    model = cfg.system.build_model(cfg.plant)
    x = np.hstack((run.position[mask], run.velocity[mask]))
    # an arm's RBF (the thesis arm's or a URDF arm's) estimates f of 3.60, one per joint
    if 'f_hat1' in state.labels and hasattr(model, 'mass_matrix'):
        from ..controllers.arm_rbf_smc import ideal_output
        from ..parameters import resolve
        from ..trajectories import ReferencePoint
        # its gains as the controller resolves them, without building it (which would
        # check the files it writes, such as rbf_smc's save_weights, as new)
        cls = cfg.system.controller_class(controller)
        lam = resolve(cls.PARAMS, cfg.controllers.get(controller, {}), controller)['lambda']
        reference = ReferencePoint(run.ref_position[mask], run.ref_velocity[mask],
                                   run.ref_acceleration[mask])
        return {'f': ideal_output(model, x, reference, lam)}
    if run.system == 'pendulum' and 'g_hat' in state.labels:
        return {'f': model.drift(x), 'g': model.input_gain(x)}
    return None


def recorded_config(run: RunData, controller: Optional[str] = None):
    """Return the RunConfig of a bag's /run_config (None: it has none this package reads)."""
    from ..config import build
    if run.run_config is None or run.system is None:
        return None
    try:
        return build(run.system, controller, documents=[run.run_config.get('params', {})])
    except ValueError:
        return None


def effort_limits(run: RunData) -> Optional[np.ndarray]:
    """
    Return the limit each input was saturated at: the run's effort_limit, or a rating below it.

    The plant's own rule (``loop.plant.effort_limits``).  None when the bag
    has no /run_config.
    """
    from ..loop.plant import effort_limits as plant_limits
    cfg = recorded_config(run)
    if cfg is None:
        return None
    model = cfg.system.build_model(cfg.simulated_plant())
    limits = plant_limits(model, float(cfg.run['effort_limit']))
    return np.broadcast_to(np.asarray(limits, dtype=float), (run.effort.shape[1],)).copy()


def _time_at_limit(effort: dict, run: RunData, mask, limits) -> None:
    """Add to each input's metrics its limit and the time it spent there (ZOH steps x dt)."""
    if limits is None:
        return
    time = run.time[mask]
    dt = float(np.median(np.diff(time))) if time.size > 1 else 0.0
    for i, name in enumerate(effort):
        at = np.abs(run.effort[mask, i]) >= limits[i] * (1.0 - 1e-12)
        effort[name]['effort_limit'] = float(limits[i])
        effort[name]['time_at_limit'] = float(np.count_nonzero(at) * dt)


def _approximation(run: RunData, controller: str, mask) -> Optional[dict]:
    truth = true_functions(run, controller, mask)
    if truth is None:
        return None
    series = run.states[controller]
    values = series.sample_at(run.time[mask])
    labels = series.labels
    if 'f_hat1' in labels:
        f_hat = values[:, f_hat_columns(labels)]
        return {'f': _rms_pair(np.linalg.norm(truth['f'] - f_hat, axis=1),
                               np.linalg.norm(truth['f'], axis=1))}
    return {name: _rms_pair(truth[name] - values[:, labels.index(f'{name}_hat')], truth[name])
            for name in ('f', 'g')}


def f_hat_columns(labels) -> list:
    """Return the columns of f_hat1, f_hat2, ... (one per joint) among an RBF's internals."""
    columns = []
    while f'f_hat{len(columns) + 1}' in labels:
        columns.append(labels.index(f'f_hat{len(columns) + 1}'))
    return columns


def _rms_pair(error, reference):
    return {'rmse': float(np.sqrt(np.nanmean(error ** 2))),
            'reference_rms': float(np.sqrt(np.nanmean(reference ** 2)))}


def _loop(run: RunData, a: float, b: float) -> Optional[dict]:
    stats = run.loop_stats
    if stats is None or not stats.labels:
        return None
    mask = (stats.time >= a) & (stats.time < b)
    if not mask.any():
        return None
    latency = stats.column('latency')[mask] * 1e3
    latency = latency[np.isfinite(latency)]
    fresh = stats.column('fresh')[mask]
    percentiles = (np.percentile(latency, [50, 90, 99]) if latency.size
                   else [math.nan] * 3)
    first = np.flatnonzero(mask)[0]
    last = np.flatnonzero(mask)[-1]

    def delta(label):
        column = stats.column(label)
        before = column[first - 1] if first > 0 else 0.0
        return int(column[last] - before)
    newer = {'extra', 'namesakes'} <= set(stats.labels)  # bags before schema 2 lack them
    return {'latency_ms': {'p50': percentiles[0], 'p90': percentiles[1],
                           'p99': percentiles[2],
                           'max': float(latency.max()) if latency.size else math.nan},
            'fresh_fraction': float(np.mean(fresh)),
            'late': delta('late'), 'missing': delta('missing'), 'rejected': delta('rejected'),
            'extra': delta('extra') if newer else None,
            'namesakes': int(np.max(stats.column('namesakes')[mask])) if newer else None}


def _rate(run: RunData) -> Optional[float]:
    """Return the run's control rate [Hz] from its /run_config, or None."""
    try:
        rate = float(run.run_config['params']['/**']['ros__parameters']['rate'])
    except (TypeError, KeyError, ValueError):
        return None
    return rate if math.isfinite(rate) and rate > 0 else None


def _holes(run: RunData, controller: str, mask) -> Optional[dict]:
    """Return the segment's steps and, per per-step topic, how many the bag lacks."""
    rate = _rate(run)
    if rate is None:
        return None
    time = run.time[mask]
    steps = int(round((time[-1] - time[0]) * rate)) + 1
    # a recorder logs commands at the latest /clock tick: up to a tick before their step
    try:
        tick = 1.0 / float(run.run_config['params']['/**']['ros__parameters']['clock_rate'])
    except (TypeError, KeyError, ValueError, ZeroDivisionError):
        tick = 0.0
    window = (time[0] - max(0.5 / rate, tick), time[-1] + 0.5 / rate)

    def lacking(series_time) -> int:
        inside = np.count_nonzero((series_time >= window[0]) & (series_time < window[1]))
        return max(0, steps - int(inside))
    missing = {'/joint_states': max(0, steps - time.size),
               '/reference': int(np.count_nonzero(np.isnan(run.ref_position[mask]).any(axis=1)))}
    if controller in run.commands:
        missing[f'/{controller}/commands'] = lacking(run.commands[controller].time)
    if run.loop_stats is not None:
        plant = run.descriptor.node_name if run.descriptor is not None else '<plant>'
        missing[f'/{plant}/loop_stats'] = lacking(run.loop_stats.time)
    return {'steps': steps, 'missing': missing, 'complete': not any(missing.values())}


def analyze(run: RunData, cutoff_hz: float = 50.0) -> dict:
    """Return the JSON-able report of ``run``."""
    segments = []
    limits = effort_limits(run)
    for controller, a, b in segments_of(run):
        mask = (run.time >= a) & (run.time < b)
        time = run.time[mask]
        joints = {}
        for j, name in enumerate(run.joint_names):
            desired = run.ref_position[mask, j]
            actual = run.position[mask, j]
            band = max(1e-6, 0.02 * float(np.nanmax(np.abs(desired))))
            tracking = metrics.tracking_metrics(desired - actual, time, band)
            initial, target, end = response.target_window(time, desired)
            joints[name] = {'tracking': tracking, 'response': {
                'actual': response.response_figures(time[:end], actual[:end], actual[0],
                                                    target, reference_initial=initial),
                'desired': response.response_figures(time[:end], desired[:end], initial,
                                                     target)}}
        effort = {f'u{i}': metrics.control_metrics(run.effort[mask, i], time, cutoff_hz)
                  for i in range(len(input_names(run)))}
        _time_at_limit(effort, run, mask, limits)
        segments.append({'controller': controller, 't_start': float(time[0]),
                         't_end': float(time[-1]), 'joints': joints, 'effort': effort,
                         'approximation': _approximation(run, controller, mask),
                         'loop': _loop(run, a, b), 'holes': _holes(run, controller, mask),
                         'parameter_changes': [
                             {'t': t, 'node': node, 'name': name, 'value': value}
                             for t, node, name, value in run.parameter_changes
                             if a <= t < b]})
    units = {'joints': {joint: joint_unit(joint, run.descriptor) for joint in run.joint_names},
             'effort': effort_unit(run.descriptor)}
    continuous = (run.run_config or {}).get('loop') == CONTINUOUS
    return json_safe({'schema': SCHEMA, 'bag': run.path, 'system': run.system,
                      'evaluation': 'continuous' if continuous else 'sampled',
                      'joints': list(run.joint_names), 'units': units,
                      'definitions': DEFINITIONS, 'segments': segments})


def format_value(value) -> str:
    """Format a table cell: 4 significant digits, '-' for a missing or non-finite number."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    if isinstance(value, float):
        return f'{value:.4g}'
    return str(value)


TRACKING_COLUMNS = ('rmse', 'max_abs_error', 'iae', 'ise', 'itae', 'steady_state_error',
                    'settling_time')
RESPONSE_COLUMNS = ('delay_time', 'rise_time', 'peak_time', 'overshoot_pct', 'settling_time')
EFFORT_COLUMNS = ('effort_rms', 'effort_peak', 'effort_min', 'effort_max', 'effort_energy',
                  'chattering', 'hf_share')


def _table(header, rows) -> List[str]:
    widths = [max(len(str(x)) for x in column) for column in zip(header, *rows)]
    line = '  '.join(h.ljust(w) for h, w in zip(header, widths))
    out = [line, '  '.join('-' * w for w in widths)]
    out += ['  '.join(str(c).ljust(w) for c, w in zip(row, widths)) for row in rows]
    return out


def format_text(report: dict) -> str:
    """Render the report as readable tables, one block per segment."""
    lines = [f'bag: {report["bag"]}  system: {report["system"]}']
    if report.get('evaluation') == 'continuous':
        lines.append('continuous loop: the law evaluated at every RK4 stage, not held over '
                     'the period (the efforts are its values at the start of each period)')
    units = report['units']
    for seg in report['segments']:
        lines.append('')
        lines.append(f'segment {seg["controller"]}: t = {seg["t_start"]:.3f} .. '
                     f'{seg["t_end"]:.3f} s')
        for change in seg.get('parameter_changes', ()):
            value = 'deleted' if change['value'] is None else safe_yaml.shown(change['value'])
            lines.append(f'parameter change at t = {change["t"]:.3f} s: '
                         f'{safe_yaml.shown(change["node"])} {safe_yaml.shown(change["name"])}'
                         f' = {value}')
        rows = [[f'{joint} (u = {units["joints"].get(joint, "")})']
                + [format_value(v['tracking'][c]) for c in TRACKING_COLUMNS]
                for joint, v in seg['joints'].items()]
        lines += _table(['tracking'] + [metric_header(c) for c in TRACKING_COLUMNS], rows)
        rows = []
        for joint, v in seg['joints'].items():
            for which in ('actual', 'desired'):
                rows.append([f'{joint} {which}'] + [format_value(v['response'][which][c])
                                                    for c in RESPONSE_COLUMNS])
        lines += [''] + _table(['response'] + [metric_header(c) for c in RESPONSE_COLUMNS],
                               rows)
        lines += _undefined_lines(seg['joints'])
        unit = units['effort']
        rows = [[f'{name} (u = {unit})'] + [format_value(values[c]) for c in EFFORT_COLUMNS]
                for name, values in seg['effort'].items()]
        lines += [''] + _table(['effort'] + [metric_header(c) for c in EFFORT_COLUMNS], rows)
        held = [f'{name} {format_value(values["time_at_limit"])} s at '
                f'{format_value(values["effort_limit"])} {unit}'
                for name, values in seg['effort'].items() if values.get('time_at_limit')]
        if held:
            lines.append('at the effort limit: ' + ', '.join(held))
        if seg['approximation']:
            lines.append('')
            for name, values in seg['approximation'].items():
                lines.append(f'approximation of {name}: RMS error {format_value(values["rmse"])} '
                             f'(RMS of {name}: {format_value(values["reference_rms"])})')
        if seg['loop']:
            loop = seg['loop']
            lat = loop['latency_ms']
            lines.append('')
            lines.append(f'commands: fresh {100 * loop["fresh_fraction"]:.2f} %, late '
                         f'{loop["late"]}, missing {loop["missing"]}, rejected '
                         f'{loop["rejected"]}; latency ms ' + ' '.join(
                             f'{k} {format_value(lat[k])}' for k in ('p50', 'p90', 'p99', 'max')))
            if (loop['namesakes'] or 0) > 1 or loop['extra']:
                lines.append(f'WARNING: {loop["namesakes"]} plants of this name were on the '
                             f'domain and {loop["extra"]} commands answered a step already '
                             'answered: commands of another plant were applied; this run is '
                             'not the one it claims')
        holes = seg.get('holes')
        if holes and not holes['complete']:
            lacking = ', '.join(f'{topic} {count}' for topic, count in holes['missing'].items()
                                if count)
            lines.append(f'WARNING: the bag lacks steps of this segment ({holes["steps"]} '
                         f'steps): {lacking}; its metrics were computed over the holes')
    return '\n'.join(lines)


def _undefined_lines(joints: dict) -> List[str]:
    """Say, under the response table, why each dash in it is one (grouped by reason)."""
    reasons = {}
    for joint, values in joints.items():
        for which in ('actual', 'desired'):
            for figure, reason in values['response'][which].get('undefined', {}).items():
                reasons.setdefault(reason, []).append(f'{joint} {which} {figure}')
    return [f'- {", ".join(where)}: {reason}' for reason, where in reasons.items()]


def flat_rows(report: dict) -> List[dict]:
    """Return one row per segment, joint or input and metric (the CSV form)."""
    rows = []
    for index, seg in enumerate(report['segments']):
        base = {'segment': index, 'controller': seg['controller']}
        for joint, values in seg['joints'].items():
            for metric, value in values['tracking'].items():
                rows.append(dict(base, item=joint, group='tracking', metric=metric,
                                 value=value))
            for which in ('actual', 'desired'):
                for metric in RESPONSE_COLUMNS:
                    rows.append(dict(base, item=joint, group=f'response_{which}',
                                     metric=metric, value=values['response'][which][metric]))
        for name, values in seg['effort'].items():
            for metric, value in values.items():
                rows.append(dict(base, item=name, group='effort', metric=metric, value=value))
        for name, values in (seg['approximation'] or {}).items():
            for metric, value in values.items():
                rows.append(dict(base, item=name, group='approximation', metric=metric,
                                 value=value))
        if seg['loop']:
            for metric, value in seg['loop']['latency_ms'].items():
                rows.append(dict(base, item='commands', group='latency_ms', metric=metric,
                                 value=value))
            for metric in ('fresh_fraction', 'late', 'missing', 'rejected'):
                rows.append(dict(base, item='commands', group='loop', metric=metric,
                                 value=seg['loop'][metric]))
        for topic, count in ((seg['holes'] or {}).get('missing') or {}).items():
            rows.append(dict(base, item=topic, group='holes', metric='missing_steps',
                             value=count))
    return rows


def json_text(report: dict) -> str:
    """Return the report as JSON text."""
    return json.dumps(report, indent=2)


def csv_text(report: dict) -> str:
    """Return the report's flat rows as CSV text."""
    stream = io.StringIO(newline='')
    writer = csv.DictWriter(stream, fieldnames=['segment', 'controller', 'item', 'group',
                                                'metric', 'value'])
    writer.writeheader()
    writer.writerows(flat_rows(report))
    return stream.getvalue()
