"""
The ``smc_control`` command line: simulate, analyze, compare, reproduce, tune, robustness.

Exit codes: 0 success, 1 the run failed (e.g. the plant diverged),
2 bad input (unknown key, invalid value, unreadable bag), with a one-line
message on stderr and no traceback.
"""

import argparse
import functools
import math
import os
import signal
import sys
import threading

from ..progress import Progress


class UsageError(Exception):
    """Bad input: reported in one line, exit code 2."""


class _HelpFormatter(argparse.HelpFormatter):
    """Show an option's default in its help, where it has one worth saying."""

    def _get_help_string(self, action):
        text = action.help or ''
        default = action.default
        unsaid = default is None or default is False or default == [] \
            or default == argparse.SUPPRESS
        if action.option_strings and not unsaid and '%(default)' not in text:
            text += ' (default: %(default)s)'
        return text


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is a --help away)."""

    def error(self, message):
        """Print ``prog: message`` and exit with code 2."""
        self.exit(2, f'{self.prog}: {message} (see --help)\n')


def number(low: float = -math.inf, high: float = math.inf, above: bool = False):
    """
    Return an argparse type: a finite float in [low, high] ((low, high] with ``above``).

    Every float literal a user types is taken (1e5, 1E-3, .5); NaN and
    infinities are refused, as are values out of the range.
    """
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
        inside = (value > low if above else value >= low) and value <= high
        if not math.isfinite(value) or not inside:
            bounds = f'{"(" if above else "["}{low:g}, {high:g}]'
            raise argparse.ArgumentTypeError(f'{text} is not a finite number in {bounds}')
        return value
    return parse


def integer(low: int, high: int):
    """Return an argparse type: an integer in [low, high]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f'{value} is not in [{low}, {high}]')
        return value
    return parse


#: the bounds of the flags every study shares
SEED = integer(0, 2**32 - 1)
COUNT = integer(1, 10_000_000)
SECONDS = number(0.0, 1e7)
WEIGHT = number(0.0, 1e6)
#: process counts: any integer here, bounded by the machine (``preflight.check_processes``)
PROCESSES = integer(-2**63, 2**63 - 1)

SYSTEM_HELP = 'arm, pendulum, cartpole or urdf (any URDF arm: --set plant.urdf=FILE or name)'


def _simulate_parser(sub):
    parser = sub.add_parser('simulate', help='run a closed loop offline and record it')
    parser.add_argument('--system', default='arm', help=SYSTEM_HELP)
    parser.add_argument('--controller', help='controller name (default from params or smc)')
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='ROS 2 params file (repeatable; later files win)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override one key, e.g. smc.k=[2,2] (repeatable)')
    parser.add_argument('--duration', type=SECONDS, help='simulated seconds')
    parser.add_argument('--rate', type=number(1.0, 100000.0), help='control rate [Hz]')
    parser.add_argument('--bag', help='write the run to this new bag directory')
    parser.add_argument('--continuous', action='store_true',
                        help='evaluate the law at every RK4 stage instead of holding it over '
                        'the period (the limit of the sampled loop; laws of the state alone: '
                        'sign, saturation or tanh switching, no adaptation)')
    parser.add_argument('--list-keys', action='store_true',
                        help='print every key --set accepts and exit')
    parser.add_argument('--from-bag', metavar='BAG',
                        help="repeat a recorded run: its system, every node's parameters "
                        '(its /run_config, over --params; --set still wins), its swaps and '
                        "its controllers' gain changes, for as long as it ran (or up to a "
                        "change of another node's parameters, or a node of its own)")
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    parser.set_defaults(func=cmd_simulate)


def _recorded_run(path: str):
    """
    Return (system, params, events, time [s] it cannot follow past or None, states).

    The events, (time [s], controller, gains), are the run's swaps and its package
    controllers' gain changes, as ``loop.single.simulate_schedule`` takes them once
    their times are steps; a swap to a node of its own or a change of another node's
    parameters ends what an offline run can repeat.
    """
    from ..bag.reader import BagError, read_run
    from ..systems import get_system
    try:
        run = read_run(path)
    except BagError as error:
        raise UsageError(str(error)) from None
    if not run.run_config or not isinstance(run.run_config.get('params'), dict):
        raise UsageError(f'{path} has no /run_config to repeat it from')
    system = run.run_config.get('system')
    try:
        known = get_system(system).controllers
    except ValueError as error:
        raise UsageError(f'{path}: {error}') from None
    events, active, stop = [], run.switches[0][1] if run.switches else None, None
    changes = [(t, name, None, None) for t, name in run.switches[1:]] + [
        (t, node.rsplit('/', 1)[-1], name, value)
        for t, node, name, value in run.parameter_changes]
    for t, controller, name, value in sorted(changes, key=lambda change: change[0]):
        if controller not in known or value is None and name is not None:
            stop = t  # another node's parameter, a node of its own, a deleted parameter
            break
        if name is None:
            active = controller
            events.append((t, controller, {}))
        else:  # the gain of the controller in the loop, or of one for when it comes in
            events.append((t, active, {controller: {name: value}}))
    return system, run.run_config['params'], events, stop, len(run.time)


def cmd_simulate(args) -> int:
    """Run ``simulate``."""
    from .. import config as run_config
    from .preflight import check_affordable
    from ..loop.plant import SimulationDiverged
    from ..loop.single import check_continuous, simulate, simulate_schedule
    if args.list_keys:
        print(key_table(_system(args.system)))
        return 0
    overrides = run_config.parse_overrides(args.set)
    documents, system, events, states = [], args.system, [], None
    if args.from_bag:
        system, document, events, stop, states = _recorded_run(args.from_bag)
        documents = [document]
        if stop is not None:  # --duration still wins
            overrides['duration'] = stop
        if stop is not None and args.duration is None:
            print(f'note: {args.from_bag} changes what an offline run cannot follow at t = '
                  f'{stop:g} s (a node of its own, or a parameter of another node); '
                  'repeating it up to then (--duration to choose)', file=sys.stderr)
    if args.duration is not None:
        overrides['duration'] = args.duration
    if args.rate is not None:
        overrides['rate'] = args.rate
    config = run_config.build(system, args.controller, args.params, overrides,
                              documents=documents)
    if states is not None and 'duration' not in overrides:  # as long as it ran
        overrides['duration'] = states * config.dt
        config = run_config.build(system, args.controller, args.params, overrides,
                                  documents=documents)
    schedule = [(round(t / config.dt), controller, gains) for t, controller, gains in events]
    if args.continuous:
        try:
            check_continuous(config.build_controller())
        except ValueError as error:
            raise UsageError(str(error)) from None
    if config.ros_run['switch_to']:
        print(f'note: switch_to {config.ros_run["switch_to"]} is a swap of a ROS run '
              f'(arm_sim and the like); this offline run keeps {config.controller}',
              file=sys.stderr)
    bag = None
    if args.bag:  # the bag libraries only for a run that records; a bad destination fails
        from ..bag.writer import BagWriter, write_result  # before the run
        bag = BagWriter(args.bag)
    try:
        try:
            check_affordable(config, args.bag, continuous=args.continuous)
        except ValueError as error:
            raise UsageError(str(error)) from None
        steps = round(config.run['duration'] * config.run['rate'])
        progress = Progress('simulating', enabled=not args.quiet, total=steps, unit='steps')
        if schedule:  # a recorded run's swaps and gain changes
            if args.continuous:
                raise UsageError('--continuous cannot repeat a run that swaps controllers or '
                                 'changes gains')
            result = simulate_schedule(config, schedule, progress=progress)
        else:
            result = simulate(config, progress=progress, continuous=args.continuous)
    except BaseException as error:
        if bag is not None:
            bag.abort()
        if not isinstance(error, SimulationDiverged):
            raise
        print(f'smc_control simulate: {error}', file=sys.stderr)
        return 1
    print(summary(result))
    if bag is not None:
        counts = write_result(result, bag, progress=Progress('writing bag',
                                                             enabled=not args.quiet))
        print(f'bag: {args.bag} ({sum(counts.values())} messages)')
    return 0


def key_table(system) -> str:
    """Return every key --set accepts with its type, default, admissible values and meaning."""
    from .. import config as run_config
    from ..safe_yaml import shown
    rows = [('key', 'type', 'default', 'admissible', 'description')]
    rows += [(key, param.kind, shown(list(param.default) if isinstance(param.default, tuple)
                                     else param.default), param.admissible(),
              param.description) for key, param in run_config.declared_keys(system)]
    widths = [max(len(str(row[i])) for row in rows) for i in range(4)]
    return '\n'.join('  '.join(str(cell).ljust(width) for cell, width in zip(row[:4], widths))
                     + '  ' + row[4] for row in rows)


def version() -> str:
    """Return the package's release: the installed distribution's, else package.xml's."""
    from importlib import metadata
    try:
        return metadata.version('smc_control')
    except metadata.PackageNotFoundError:
        import os
        import re
        path = os.path.join(os.path.dirname(os.path.dirname(__file__)), 'package.xml')
        with open(path, encoding='utf-8') as handle:
            return re.search(r'<version>([^<]+)</version>', handle.read()).group(1)


class _VersionAction(argparse.Action):
    """``--version``: print the release, looked up only when asked for."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="show the program's version number and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(f'smc_control {version()}')
        parser.exit()


def _system(name):
    from ..systems import get_system
    try:
        return get_system(name)
    except ValueError as error:
        raise UsageError(str(error)) from None


def summary(result) -> str:
    """Short text summary: RMS error over the last 5 s, peak effort, chattering."""
    import numpy as np
    from ..analysis import metrics
    time = result.time
    start = max(time[0], time[-1] - 5.0) if len(time) else 0.0
    window = time >= start
    config = result.config
    loop = ', continuous loop (the law at every RK4 stage)' if result.continuous else ''
    lines = [f'{config.system.name} / {config.controller}: {len(time)} steps at '
             f'{config.run["rate"]:g} Hz, {time[-1] + config.dt if len(time) else 0:g} s'
             f'{loop}']
    error = result.ref_position - result.position()
    for j, name in enumerate(config.system.joint_names):
        lines.append(f'  {name:8s} RMS error (t >= {start:g} s): '
                     f'{metrics.rmse(error[window, j], time[window]):.3e}')
    for i in range(result.effort.shape[1]):
        u = result.effort[:, i]
        lines.append(f'  effort[{i}] peak {np.max(np.abs(u)):.3f}, range [{u.min():.3f}, '
                     f'{u.max():.3f}], chattering {metrics.total_variation_rate(u, time):.1f}'
                     f' /s')
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every subcommand."""
    parser = _Parser(
        prog='smc_control', description='Sliding mode and RBF neural adaptive control.',
        formatter_class=_HelpFormatter)
    parser.add_argument('--version', action=_VersionAction)
    sub = parser.add_subparsers(dest='command', required=True, parser_class=functools.partial(
        _Parser, formatter_class=_HelpFormatter))
    _simulate_parser(sub)
    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


def _analyze_parser(sub):
    parser = sub.add_parser('analyze', help='metrics, tables and plots of a recorded run')
    parser.add_argument('bag')
    parser.add_argument('--from', dest='t_from', type=number(), help='start of the window [s]')
    parser.add_argument('--to', dest='t_to', type=number(), help='end of the window [s]')
    parser.add_argument('--json', help='write the report as JSON')
    parser.add_argument('--csv', help='write the report as CSV (one row per metric)')
    parser.add_argument('--plots', help='write PNG figures into this directory')
    parser.add_argument('--cutoff', type=number(0.0, 1e6, above=True), default=50.0,
                        help='high-frequency share cutoff [Hz] (default 50)')
    _add_force(parser)
    parser.set_defaults(func=cmd_analyze)


def _add_force(parser):
    parser.add_argument('--force', action='store_true',
                        help='replace existing output files and directories')


def _check_outputs(args, **kinds):
    """Refuse every output destination given in ``args`` before any work is done."""
    from ..outputs import check_new
    for name, kind in kinds.items():
        path = getattr(args, name)
        if path:
            check_new(path, kind, args.force)


def _write_plots(plot, directory, force, *args):
    """Write figures with ``plot(*args, directory)`` into a new ``directory``; print a line."""
    from ..outputs import writing
    with writing(directory, 'directory', force) as path:
        written = plot(*args, path)
    print(f'{len(written)} figures in {directory}', file=sys.stderr)


def cmd_analyze(args) -> int:
    """Run ``analyze``."""
    from ..analysis import report
    from ..bag.reader import read_run
    from ..outputs import write_text
    if args.t_from is not None and args.t_to is not None and args.t_from > args.t_to:
        raise UsageError(f'--from {args.t_from:g} is after --to {args.t_to:g}')
    _check_outputs(args, json='file', csv='file', plots='directory')
    run = read_run(args.bag, args.t_from, args.t_to)
    result = report.analyze(run, cutoff_hz=args.cutoff)
    print(report.format_text(result))
    if args.json:
        write_text(args.json, report.json_text(result), args.force)
    if args.csv:
        write_text(args.csv, report.csv_text(result), args.force)
    if args.plots:
        from ..analysis.plots import plot_run
        _write_plots(plot_run, args.plots, args.force, run)
    return 0


def _animate_parser(sub):
    parser = sub.add_parser('animate', help='the plant of a recorded run moving (GIF or MP4)')
    parser.add_argument('bag')
    parser.add_argument('--out', default=None,
                        help='FILE.gif, or FILE.mp4 where ffmpeg is installed (default: '
                        'BAG.gif beside the bag)')
    parser.add_argument('--speed', type=number(1e-3, 1e3), default=1.0,
                        help='simulated seconds per second of animation (default 1)')
    parser.add_argument('--fps', type=number(1.0, 120.0), default=25.0,
                        help='frames per second (default 25)')
    parser.add_argument('--from', dest='t_from', type=number(), help='start of the window [s]')
    parser.add_argument('--to', dest='t_to', type=number(), help='end of the window [s]')
    _add_force(parser)
    parser.set_defaults(func=cmd_animate)


def cmd_animate(args) -> int:
    """Run ``animate``."""
    from ..analysis.animate import animate
    from ..bag.reader import read_run
    out = args.out or args.bag.rstrip(os.sep) + '.gif'
    _check_outputs(argparse.Namespace(out=out, force=args.force), out='file')
    run = read_run(args.bag, args.t_from, args.t_to)
    frames = animate(run, out, args.fps, args.speed, args.force,
                     Progress(f'animating {len(run.time)} steps', total=None))
    print(f'{frames} frames in {out}', file=sys.stderr)
    return 0


def _compare_parser(sub):
    parser = sub.add_parser('compare', help='key metrics of several runs side by side')
    parser.add_argument('bags', nargs='+')
    parser.add_argument('--format', choices=('markdown', 'csv', 'json'), default='markdown',
                        help='table format')
    parser.add_argument('--plots', help='write overlay PNG figures into this directory')
    _add_force(parser)
    parser.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    """Run ``compare``."""
    from ..analysis import compare
    from ..bag.reader import read_run
    _check_outputs(args, plots='directory')
    runs = [read_run(path) for path in args.bags]
    table = compare.key_metrics(runs)
    print(compare.render(table, args.format))
    if args.plots:
        from ..analysis.plots import plot_compare
        _write_plots(plot_compare, args.plots, args.force, runs, table['runs'])
    return 0


def _reproduce_parser(sub):
    parser = sub.add_parser('reproduce', help='run every thesis chapter 5 scenario, '
                            'write bags, figures and REPORT.md')
    parser.add_argument('--out', default='runs/reproduce', help='output directory (new)')
    parser.add_argument('--jobs', type=PROCESSES, default=2, help='parallel processes')
    parser.add_argument('--duration', type=number(), default=10.0,
                        help='seconds per scenario')
    _add_force(parser)
    parser.set_defaults(func=cmd_reproduce)


def cmd_reproduce(args) -> int:
    """Run ``reproduce``."""
    from ..outputs import writing
    from ..studies.reproduce import reproduce, ScenarioProgress
    from .preflight import check_processes
    if not 0.1 <= args.duration <= 3600:  # a scenario needs some periods of its reference
        raise UsageError(f'--duration must be in [0.1, 3600] s, got {args.duration:g}')
    try:
        check_processes(args.jobs, '--jobs')
    except ValueError as error:
        raise UsageError(str(error)) from None
    with writing(args.out, 'directory', args.force) as path:
        results = reproduce(path, args.jobs, args.duration, progress=ScenarioProgress())
    print(f'{len(results)} scenarios; report: {args.out}/REPORT.md')
    return 0


def _add_run_options(parser):
    parser.add_argument('--system', default='arm', help=SYSTEM_HELP)
    parser.add_argument('--controller', required=True, help='controller name')
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='ROS 2 params file (repeatable; later files win)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override one key (repeatable)')
    parser.add_argument('--duration', type=SECONDS, help='simulated seconds per run')
    parser.add_argument('--seed', type=SEED, default=0, help='random seed (same seed, '
                        'same result)')


def _tune_parser(sub):
    parser = sub.add_parser('tune', help='tune gains with differential evolution')
    _add_run_options(parser)
    parser.add_argument('--objective', choices=('itae', 'rmse'), default='itae',
                        help='tracking term of the objective')
    parser.add_argument('--budget', type=COUNT, default=300, help='simulations to spend')
    parser.add_argument('--samples', type=COUNT, default=1,
                        help='perturbed plants each gain set is scored on (robust tuning)')
    parser.add_argument('--spread', type=number(0.0, 0.99), default=0.2,
                        help='relative spread of the perturbed plant parameters')
    parser.add_argument('--w-chattering', type=WEIGHT, default=0.1,
                        help='weight of the chattering index in the objective')
    parser.add_argument('--w-peak', type=WEIGHT, default=0.1,
                        help='weight of the peak effort in the objective')
    parser.add_argument('--out', help='write the tuned gains as a params YAML')
    parser.add_argument('--json', help='write the full result (gains, objectives, counts) '
                        'as JSON')
    _add_cluster_options(parser)
    _add_force(parser)
    parser.set_defaults(func=cmd_tune)


def _add_cluster_options(parser):
    parser.add_argument('--workers', type=PROCESSES, default=1,
                        help='run the chunks on a local Dask cluster of this many worker '
                        'processes (1: in this process)')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='run the chunks on a running Dask cluster (tcp://HOST:PORT of '
                        '`dask scheduler`; its workers need this package)')
    parser.add_argument('--stall-timeout', type=number(1.0, 1e6), default=300.0, metavar='S',
                        help='on a cluster, give up when no chunk finishes for this long [s]')


def _engine(args):
    """Return the ``cluster.Engine`` that ``--workers`` and ``--scheduler`` ask for."""
    from ..studies.cluster import Engine
    from .preflight import check_processes
    try:
        check_processes(args.workers, '--workers')
    except ValueError as error:
        raise UsageError(str(error)) from None
    if args.scheduler is not None and args.workers != 1:
        raise UsageError('give --workers or --scheduler, not both')
    engine = Engine(args.workers, args.scheduler, stall_timeout=args.stall_timeout,
                    say=lambda line: print(line, file=sys.stderr))
    print(f'running {engine.describe()}', file=sys.stderr)
    return engine


def _tune_progress():
    clock = Progress('tuning', unit='generations')

    def report(generation, total, best):
        clock.total = total
        print(f'generation {generation}/{total}: best objective {best:.4f}; '
              f'{clock.line(generation / total)}', file=sys.stderr)
    return report


def cmd_tune(args) -> int:
    """Run ``tune``."""
    import yaml
    from ..outputs import write_json, write_text
    from ..studies.tune import params_document, tune
    from .. import config as run_config
    config = run_config.build(args.system, args.controller, args.params,
                              run_config.parse_overrides(args.set))
    if args.budget < 1 or args.samples < 1 or not 0 <= args.spread < 1:
        raise UsageError('--budget and --samples must be >= 1, --spread in [0, 1)')
    _check_outputs(args, out='file', json='file')
    duration = _study_duration(args, 3.0)
    try:
        with _engine(args) as engine:
            result = tune(config, budget=args.budget, seed=args.seed, objective=args.objective,
                          duration=duration, samples=args.samples, spread=args.spread,
                          w_chattering=args.w_chattering, w_peak=args.w_peak,
                          progress=_tune_progress(), engine=engine)
    except ValueError as error:
        raise UsageError(str(error)) from None
    print(f'objective before {result["before"]:.4f}, after {result["after"]:.4f} '
          f'({result["evaluations"]} simulations, {result["generations"]} generations)')
    for name, value in result['gains'].items():
        print(f'  {args.controller}.{name}: {result["start"][name]} -> {value}')
    if args.out:
        header = (f'# smc_control tune --system {args.system} --controller {args.controller}: '
                  f'objective ({args.objective}, {duration:g} s, {args.samples} plant(s)) '
                  f'{result["before"]:.4f} -> {result["after"]:.4f}\n')
        write_text(args.out, header + yaml.safe_dump(params_document(config, result),
                                                     sort_keys=False), args.force)
        print(f'params: {args.out}')
    if args.json:
        write_json(args.json, dict(result, system=args.system, controller=args.controller,
                                   objective=args.objective, duration=duration,
                                   samples=args.samples, spread=args.spread, seed=args.seed),
                   args.force)
    return 0


def _robustness_parser(sub):
    parser = sub.add_parser('robustness', help='Monte Carlo over plant parameters')
    _add_run_options(parser)
    parser.add_argument('--samples', type=COUNT, default=200, help='perturbed plants to run')
    parser.add_argument('--spread', type=number(0.0, 0.99), default=0.2,
                        help='relative spread of every perturbable plant parameter')
    parser.add_argument('--divergence-error', type=number(0.0, 1e6, above=True), default=2.0,
                        help='a run whose tracking error exceeds this has diverged')
    parser.add_argument('--plots', help='write histograms and the error envelope here')
    parser.add_argument('--json', help='write the summary and every sample (plant, metrics) '
                        'as JSON')
    _add_cluster_options(parser)
    _add_force(parser)
    parser.set_defaults(func=cmd_robustness)


def _study_duration(args, default: float) -> float:
    """Return the simulated seconds per run of ``tune`` and ``robustness``, checked."""
    duration = default if args.duration is None else args.duration
    if not 0 < duration <= 3600:
        raise UsageError(f'--duration must be in (0, 3600] s, got {duration:g}')
    return duration


def cmd_robustness(args) -> int:
    """Run ``robustness``."""
    from ..studies.cluster import chunk_size
    from ..outputs import write_json
    from ..studies.robustness import format_table, plot, study
    from .. import config as run_config
    config = run_config.build(args.system, args.controller, args.params,
                              run_config.parse_overrides(args.set))
    if not 1 <= args.samples <= 10_000_000 or not 0 <= args.spread < 1:
        raise UsageError('--samples must be in [1, 10000000] and --spread in [0, 1)')
    _check_outputs(args, json='file', plots='directory')
    duration = _study_duration(args, 5.0)
    with _engine(args) as engine:
        size = chunk_size(args.samples)
        print(f'{args.samples} samples in {math.ceil(args.samples / size)} chunk(s) of up to '
              f'{size}', file=sys.stderr)
        summary = study(config, args.samples, args.spread, args.seed, duration,
                        args.divergence_error, engine=engine,
                        progress=Progress('monte carlo', total=args.samples, unit='runs'))
    print(format_table(summary))
    if args.json:
        write_json(args.json, {k: v for k, v in summary.items() if k != 'result'}, args.force)
    if args.plots:
        _write_plots(plot, args.plots, args.force, summary)
    return 0


def _sampling_parser(sub):
    parser = sub.add_parser('sampling', help='accuracy of each switching law against the '
                            'control period (log-log slopes)')
    parser.add_argument('--periods', type=number(), nargs='+', metavar='S',
                        help='control periods [s] (default: 10 ms to 0.05 ms)')
    parser.add_argument('--laws', nargs='+', metavar='NAME',
                        help='switching functions (default: sign, saturation, '
                        'super_twisting, implicit)')
    parser.add_argument('--duration', type=number(0.1, 60.0), default=4.0,
                        help='simulated seconds per run; the last half is measured')
    parser.add_argument('--json', help='write the figures and slopes as JSON')
    parser.add_argument('--plots', help='write sampling.png into this directory')
    _add_force(parser)
    parser.set_defaults(func=cmd_sampling)


def cmd_sampling(args) -> int:
    """Run ``sampling``."""
    from ..controllers.switching import KINDS
    from ..outputs import write_json
    from ..studies import sampling
    periods = tuple(args.periods or sampling.PERIODS)
    laws = tuple(args.laws or sampling.LAWS)
    try:
        sampling.check_periods(periods)
    except ValueError as error:
        raise UsageError(str(error)) from None
    unknown = [law for law in laws if law not in KINDS]
    if unknown or len(set(laws)) != len(laws):
        raise UsageError(f'--laws takes distinct names of {", ".join(KINDS)}; got '
                         f'{" ".join(laws)}')
    _check_outputs(args, json='file', plots='directory')
    runs = len(periods) * len(laws)
    summary = sampling.study(laws, periods, args.duration,
                             progress=Progress('sampling', total=runs, unit='runs'))
    print(sampling.format_table(summary))
    if args.json:
        write_json(args.json, summary, args.force)
    if args.plots:
        _write_plots(sampling.plot, args.plots, args.force, summary)
    return 0


def _recover_parser(sub):
    parser = sub.add_parser('recover', help='rebuild a readable bag from one cut short '
                            '(a recording killed before it closed)')
    parser.add_argument('bag', help='the partial bag (DIR.partial), or its .mcap file')
    parser.add_argument('--out', help='the new bag (default: the name without .partial, '
                        'or BAG-recovered)')
    parser.set_defaults(func=cmd_recover)


def cmd_recover(args) -> int:
    """Run ``recover``."""
    from ..bag.recover import default_destination, recover
    out = args.out or default_destination(args.bag)
    report = recover(args.bag, out)
    print(report.summary())
    return 0


def _params_parser(sub):
    parser = sub.add_parser('params', help='print (or write) the params file of a system '
                            'with every parameter at its default: config/<system>.yaml')
    parser.add_argument('--system', default='arm', help=SYSTEM_HELP)
    parser.add_argument('--out', help='write it to this file instead of printing it')
    _add_force(parser)
    parser.set_defaults(func=cmd_params)


def cmd_params(args) -> int:
    """Run ``params``."""
    from .. import config as run_config
    from ..outputs import write_text
    text = run_config.params_file_text(_system(args.system))
    if args.out:
        write_text(args.out, text, args.force)
    else:
        sys.stdout.write(text)
    return 0


_EXTRA_COMMANDS = [_analyze_parser, _animate_parser, _compare_parser, _reproduce_parser,
                   _tune_parser,
                   _robustness_parser, _sampling_parser, _recover_parser, _params_parser]


def one_line(error: Exception, limit: int = 500) -> str:
    """Return an error's message as one line of at most ``limit`` characters."""
    text = ' '.join(str(error).split()) or type(error).__name__
    return text if len(text) <= limit else text[:limit] + '...'


#: the errors a command reports in one line, by the module that defines them, and the exit
#: code of each: 2 bad input, 1 a failed run
_EXPECTED = (('smc_control.config', 'ConfigError', 2), ('smc_control.bag.reader', 'BagError', 2),
             ('smc_control.outputs', 'OutputError', 2), ('smc_control.outputs', 'WriteFailed', 1),
             ('smc_control.studies.cluster', 'ClusterError', 1))


def exit_code(error: Exception):
    """
    Return the exit code of an error a command reports in one line, None for any other.

    Only modules already loaded are looked at: an error can only come from a
    module that was imported, so the start-up imports nothing for this.
    """
    if isinstance(error, UsageError):
        return 2
    for module, name, code in _EXPECTED:
        loaded = sys.modules.get(module)
        if loaded is not None and isinstance(error, getattr(loaded, name)):
            return code
    return None


class Terminated(BaseException):
    """SIGTERM: unwinds like Ctrl-C, so every command stops its processes and cleans up."""


def _terminate(signum, frame):
    raise Terminated()


def main(argv=None) -> int:
    """Entry point of the ``smc_control`` console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, --version, or a usage error already printed
        return stop.code
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    else:
        previous = None
    try:
        return args.func(args)
    except Exception as error:
        code = exit_code(error)
        if code is None:
            raise
        print(f'smc_control {args.command}: {one_line(error)}', file=sys.stderr)
        return code
    except KeyboardInterrupt:
        print(f'smc_control {args.command}: interrupted', file=sys.stderr)
        return 130
    except Terminated:
        print(f'smc_control {args.command}: terminated', file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
