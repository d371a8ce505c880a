"""Key metrics of several runs side by side (``smc_control compare``)."""

import csv
import io
import json
import os
from typing import List

from . import report
from .units import labelled
from ..bag.reader import RunData


def key_metrics(runs: List[RunData]) -> dict:
    """Return {'runs': names, 'rows': [(metric, [value per run])]} from each run's last segment."""
    names, columns = [], []
    for run in runs:
        result = report.analyze(run)
        segment = result['segments'][-1]
        label = os.path.basename(os.path.normpath(run.path))
        loop = ', continuous' if result['evaluation'] == 'continuous' else ''
        names.append(f'{label} ({segment["controller"]}{loop})')
        values = {}
        for joint, data in segment['joints'].items():
            tracking, actual = data['tracking'], data['response']['actual']
            values[f'{joint} RMSE'] = tracking['rmse']
            values[f'{joint} max abs error'] = tracking['max_abs_error']
            values[f'{joint} ITAE'] = tracking['itae']
            values[f'{joint} overshoot %'] = actual['overshoot_pct']
            values[f'{joint} settling time [s]'] = tracking['settling_time']
        for name, data in segment['effort'].items():
            values[f'{name} RMS'] = data['effort_rms']
            values[f'{name} peak'] = data['effort_peak']
            values[f'{name} chattering'] = data['chattering']
        columns.append(values)
    metrics = list(dict.fromkeys(k for column in columns for k in column))
    rows = [(metric, [column.get(metric) for column in columns]) for metric in metrics]
    system = runs[0].descriptor if runs else None
    return {'runs': names, 'rows': rows,
            'labels': {metric: labelled(metric, system) for metric in metrics}}


def render(table: dict, fmt: str) -> str:
    """Render the table as markdown, CSV or JSON."""
    if fmt == 'json':
        return json.dumps({'runs': table['runs'],
                           'metrics': dict(table['rows'])}, indent=2)
    if fmt == 'csv':
        out = io.StringIO()
        writer = csv.writer(out)
        writer.writerow(['metric'] + table['runs'])
        for metric, values in table['rows']:
            writer.writerow([table['labels'][metric]] + ['' if v is None else v for v in values])
        return out.getvalue().rstrip('\n')
    lines = ['| metric | ' + ' | '.join(table['runs']) + ' |',
             '|---|' + '---|' * len(table['runs'])]
    for metric, values in table['rows']:
        lines.append(f'| {table["labels"][metric]} | '
                     + ' | '.join(report.format_value(v) for v in values) + ' |')
    return '\n'.join(lines)
