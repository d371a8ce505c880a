"""
Monte Carlo robustness of a tuning: the spread of tracking, effort and chattering.

Each sample draws every perturbed plant parameter uniformly within
+-``spread`` (relative) of its nominal value: masses and lengths (or each
entry of the p-vector) for the arm, plus the friction coefficient and the
disturbance amplitude (which matter where friction and disturbance are on);
cart and pole masses, length and disturbance for the pendulum; masses,
length, inertia and cart friction for the cart-pole.  The controller keeps
the nominal model.  All samples run at once on the batched simulator; a
sample diverges when its state becomes non-finite or its tracking error
exceeds ``divergence_error``.
"""

from typing import List, Optional

import numpy as np

from .cluster import simulate_study
from ..analysis.units import labelled
from ..config import RunConfig


def perturbed_names(config: RunConfig) -> tuple:
    """Return the plant parameters a robustness study perturbs for ``config`` (its System's)."""
    names = config.system.perturbed
    return names[config.plant['model']] if isinstance(names, dict) else names


def sample_plants(config: RunConfig, samples: int, spread: float, seed: int) -> List[dict]:
    """Draw ``samples`` plant override dicts within +-spread of the nominal values."""
    names = perturbed_names(config)
    nominals = [np.asarray(config.plant[name], dtype=float) for name in names]
    # one draw for the whole study, in the order of a draw per sample and parameter
    widths = [max(nominal.size, 1) for nominal in nominals]
    scales = np.random.default_rng(seed).uniform(1.0 - spread, 1.0 + spread,
                                                 size=(samples, sum(widths)))
    columns, start = {}, 0
    for name, nominal, width in zip(names, nominals, widths):
        values = nominal.reshape(-1) * scales[:, start:start + width]
        columns[name] = ([tuple(row) for row in values.tolist()] if nominal.ndim
                         else values[:, 0].tolist())
        start += width
    return [{name: columns[name][k] for name in names} for k in range(samples)]


def _stats(values: np.ndarray) -> dict:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {k: float('nan') for k in ('mean', 'p5', 'p50', 'p95', 'max')}
    p5, p50, p95 = np.percentile(finite, [5, 50, 95])
    return {'mean': float(finite.mean()), 'p5': float(p5), 'p50': float(p50),
            'p95': float(p95), 'max': float(finite.max())}


def study(config: RunConfig, samples: int = 200, spread: float = 0.2, seed: int = 0,
          duration: Optional[float] = None, divergence_error: float = 2.0,
          progress=None, engine=None) -> dict:
    """
    Run the Monte Carlo study; return its summary (and the batch result).

    ``engine`` (a ``cluster.Engine``) says where the chunks run; the numbers
    do not depend on it.
    """
    plants = sample_plants(config, samples, spread, seed)
    duration = config.run['duration'] if duration is None else duration
    result = simulate_study(engine, config, plants, duration=duration,
                            metrics_from=duration / 2, divergence_error=divergence_error,
                            envelope_every=max(1, int(config.run['rate'] // 100)),
                            progress=progress)
    joints, inputs = config.system.joint_names, config.system.n_inputs
    table = {}
    for j, joint in enumerate(joints):
        table[f'{joint} RMSE'] = _stats(result.rmse[:, j])
    for i in range(inputs):
        table[f'u{i} peak'] = _stats(result.effort_peak[:, i])
        table[f'u{i} chattering'] = _stats(result.chattering[:, i])
    score = np.nansum(result.rmse, axis=1)
    score[result.diverged] = np.inf
    worst = int(np.argmax(score))
    return {'system': config.system.name, 'controller': config.controller,
            'samples': samples, 'spread': spread, 'seed': seed, 'duration': duration,
            'perturbed': list(perturbed_names(config)),
            'diverged_fraction': float(result.diverged.mean()),
            'metrics': table, 'labels': {name: labelled(name, config.system) for name in table},
            'worst': {'sample': worst, 'diverged': bool(result.diverged[worst]),
                      'rmse': result.rmse[worst].tolist(), 'plant': plants[worst]},
            'members': {'plant': plants, 'rmse': result.rmse.tolist(),
                        'itae': result.itae.tolist(), 'effort_peak': result.effort_peak.tolist(),
                        'chattering': result.chattering.tolist(),
                        'diverged': result.diverged.tolist(),
                        'diverged_at': result.diverged_at.tolist()},
            'result': result}


def format_table(summary: dict) -> str:
    """Render the summary as a text table."""
    lines = [f'{summary["system"]} / {summary["controller"]}: {summary["samples"]} samples, '
             f'+-{100 * summary["spread"]:g} % on {", ".join(summary["perturbed"])}; '
             f'metrics over the second half of {summary["duration"]:g} s',
             f'diverged: {100 * summary["diverged_fraction"]:.1f} %', '',
             f'{"metric":24s} {"mean":>10s} {"p5":>10s} {"p50":>10s} {"p95":>10s} '
             f'{"max":>10s}']
    for name, stats in summary['metrics'].items():
        cells = ' '.join(f'{stats[k]:10.4g}' for k in ('mean', 'p5', 'p50', 'p95', 'max'))
        lines.append(f'{summary["labels"][name]:24s} {cells}')
    worst = summary['worst']
    lines += ['', f'worst case: sample {worst["sample"]}'
              f'{" (diverged)" if worst["diverged"] else ""}, RMSE '
              f'{", ".join(f"{v:.4g}" for v in worst["rmse"])}, plant {worst["plant"]}']
    return '\n'.join(lines)


def plot(summary: dict, directory: str) -> List[str]:
    """Write histograms of each metric and the tracking-error envelope."""
    import os
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    os.makedirs(directory, exist_ok=True)
    result = summary['result']
    written = []
    columns = [('RMSE', result.rmse), ('peak effort', result.effort_peak),
               ('chattering', result.chattering)]
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for axis, (label, values) in zip(axes, columns):
        for k in range(values.shape[1]):
            finite = values[:, k][np.isfinite(values[:, k])]
            if finite.size:
                axis.hist(finite, bins=30, alpha=0.6, label=f'#{k}')
        axis.set(xlabel=label, ylabel='samples')
        axis.legend(fontsize=8)
    fig.suptitle(f'{summary["system"]}/{summary["controller"]}: {summary["samples"]} '
                 f'samples, +-{100 * summary["spread"]:g} %')
    fig.tight_layout()
    path = os.path.join(directory, 'robustness_histograms.png')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    envelope, t = result.error_envelope, result.envelope_time
    fig, axes = plt.subplots(envelope.shape[2], 1, figsize=(7, 2.6 * envelope.shape[2]),
                             squeeze=False)
    for j in range(envelope.shape[2]):
        axis = axes[j, 0]
        axis.fill_between(t, envelope[:, 0, j], envelope[:, 2, j], alpha=0.3,
                          label='min..max')
        axis.plot(t, envelope[:, 1, j], label='mean')
        axis.set(xlabel='time [s]', ylabel=f'error joint {j + 1}')
        axis.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(directory, 'robustness_envelope.png')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written
