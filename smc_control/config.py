"""
Run configuration: defaults, ROS 2 params files and ``key=value`` overrides.

One configuration describes a run offline and on the ROS graph.  Params files
use the ``--ros-args --params-file`` layout, so the files in ``config/`` serve
``smc_control simulate --params`` and the ROS nodes alike:

.. code-block:: yaml

    /**:                      # every node: rate, plant model, reference
      ros__parameters:
        rate: 1000.0
        plant: {friction: true}
        reference: {amplitude: [1.0, 1.0], omega: [3.14159, 3.14159]}
    arm_sim:                  # the plant node: run parameters
      ros__parameters:
        controller: smc
    smc:                      # one section per controller node
      ros__parameters:
        lambda: [10.0, 10.0]

Flattened, the keys are ``plant.NAME``, ``reference.NAME``, ``CONTROLLER.NAME``
and the run parameters (``rate``, ``initial_state``, ...); ``--set`` takes the
same keys with YAML values (``--set smc.k=[2,2] --set plant.friction=true``).
"""

from dataclasses import dataclass, field
import re
from typing import Dict, Iterable, Optional

from . import safe_yaml
from .inputs import NotARegularFile, open_regular
from .parameters import Param, resolve
from .strictness import BEST_EFFORT, STRICT
from .systems import get_system, System
from .trajectories import Trajectory


#: a controller's name, the first token of its topics /<name>/commands and /<name>/state:
#: one ROS name token, short enough for every topic built from it
CONTROLLER_NAME = r'[A-Za-z][A-Za-z0-9_]{0,63}'
#: run parameters every node reads (from the ``/**`` section of a params file)
SHARED_RUN_KEYS = ('rate', 'clock_rate')


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message says which and why."""


#: the process's scheduling, a parameter of the plant, reference and controller nodes
THREAD_PRIORITY = Param(
    'thread_priority', 0, 'SCHED_FIFO priority (1 to 99) for every thread of the process, as '
    "ros2_control's controller manager sets; 0 leaves the scheduler alone. Realtime runs at "
    '1 kHz want it; it needs CAP_SYS_NICE or an rtprio limit', low=0, high=99,
    read_only=True)


def run_params(system: System) -> tuple:
    """Declare the plant node's run parameters for ``system``."""
    n_states = len(system.initial_state)
    return (
        Param('controller', 'smc' if 'smc' in system.controllers else 'none',
              'active controller: ' + ', '.join(system.controllers) + '; on the ROS graph also '
              'any node publishing std_msgs/Float64MultiArray efforts on /<name>/commands '
              'or stamped sensor_msgs/JointState ones on /<name>/joint_commands',
              pattern=CONTROLLER_NAME),
        Param('rate', 1000.0, 'control rate [Hz]', low=1.0, high=100000.0, read_only=True),
        Param('clock_rate', 100.0, 'lockstep: /clock publications per simulated second, at '
              'most one per control step (realtime ticks every step, in the idle rest of '
              'the period); the reference node publishes this far ahead', low=1e-3,
              high=100000.0, read_only=True),
        Param('substeps', 1, 'RK4 integration substeps per control period', low=1,
              high=1000, read_only=True),
        Param('duration', 10.0, 'simulated time to run [s] (0: until stopped)', low=0.0),
        Param('effort_limit', system.effort_limit, 'symmetric saturation of every effort',
              low=0.0),
        Param('initial_state', system.initial_state, 'initial state [positions, velocities]',
              length=n_states, read_only=True),
        Param('state_limit', 1000.0, 'a state component beyond this stops the run', low=0.0),
        Param('mode', 'lockstep', 'realtime (paced to the wall clock) or lockstep (waits for '
              'each command)', choices=('realtime', 'lockstep'), read_only=True),
        Param('real_time_factor', 1.0, 'sim seconds per wall second in realtime mode; '
              '0 in lockstep means as fast as possible', low=0.0, read_only=True),
        Param('bag', '', 'record the run to this new rosbag2 MCAP directory', read_only=True),
        Param('peer_timeout', 30.0, 'lockstep: wall seconds the plant waits for the active '
              'controller (and, at start, for its peers) before it stops with exit code 1',
              low=0.1, high=86400.0),
        Param('watchdog_periods', 20, 'realtime: zero effort after this many periods without '
              'a command', low=1, high=1000000),
        Param('plant_only', False, 'arm_sim and the like: start the plant node alone, leaving '
              'reference and controllers to other processes', read_only=True),
        THREAD_PRIORITY,
    )


def ros_run_params() -> tuple:
    """
    Declare the plant node's parameters that only a ROS run uses: swaps and the recorder.

    A params file may hold them (a swap stated at start is part of a run);
    the offline loop runs one controller and only validates them.
    """
    return (
        Param('switch_at', -1.0, 'simulated time [s] of a swap: the first step at or after '
              'it. Set with controller in one request, the time that change takes effect; at '
              'start, with switch_to. Negative (or a time already reached) means the next '
              'step; a time already past when it is set is refused', low=-1.0),
        Param('switch_strictness', STRICT, 'a swap whose new controller is missing or cannot '
              'be activated: strict refuses it (the old one stays active), best_effort '
              'deactivates the old one and runs on with zero effort',
              choices=(STRICT, BEST_EFFORT)),
        Param('switch_to', '', 'at start: the controller to swap in at switch_at (empty: '
              'none), for a run whose swap is part of its parameters',
              pattern=f'(|{CONTROLLER_NAME})', read_only=True),
        Param('publish_tf', True, 'publish /tf and /tf_static live where tf2_msgs is '
              'installed; false leaves them to robot_state_publisher (a bag records them '
              'either way)', read_only=True),
        Param('wait_for_recorder', False, 'lockstep: a recorder node (named recorder) is part '
              "of the run: start once it subscribes to the loop's topics, and never run "
              'further ahead of what it has received than its queues hold, so that it keeps '
              'every message', read_only=True),
    )


def clock_interval(run: dict) -> int:
    """
    Return the control steps between two /clock publications in lockstep mode.

    Every node reads time from message stamps, so /clock only has to keep
    use_sim_time clocks current; at 1 kHz a tick per step cost more than the
    control law (as Gazebo, the plant throttles it, here to ``clock_rate``).
    """
    return max(1, int(round(run['rate'] / run['clock_rate'])))


@dataclass
class RunConfig:
    """A fully resolved run: every section validated against its declarations."""

    system: System
    controller: str
    run: dict
    plant: dict
    reference: dict
    controllers: Dict[str, dict] = field(default_factory=dict)
    #: parameters of the simulated plant when they differ from the nominal ``plant`` the
    #: controllers are built with (robustness studies); None means the same
    true_plant: Optional[dict] = None
    #: the ROS run's own parameters (``ros_run_params``): not part of an offline run
    ros_run: dict = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.run['rate']

    def trajectory(self) -> Trajectory:
        """Build the run's reference trajectory."""
        return Trajectory(self.reference)

    def simulated_plant(self) -> dict:
        """Return the parameters of the plant that is simulated."""
        return self.plant if self.true_plant is None else self.true_plant

    def with_true_plant(self, overrides: dict) -> 'RunConfig':
        """Return a copy whose simulated plant differs from the nominal one by ``overrides``."""
        from dataclasses import replace
        plant = resolve(self.system.model_params, dict(self.plant, **overrides), 'plant')
        self.system.build_model(plant)
        return replace(self, true_plant=plant)

    def build_controller(self, name: Optional[str] = None):
        """Instantiate a controller (the active one by default) for this run."""
        name = name or self.controller
        return self.system.build_controller(name, self.plant, self.dt,
                                            self.controllers.get(name, {}), self.trajectory())

    def as_params_file(self) -> dict:
        """Return this configuration in the params-file layout (round-trips through load)."""
        node = {k: v for k, v in self.run.items() if k not in SHARED_RUN_KEYS}
        node['controller'] = self.controller
        shared = {k: self.run[k] for k in SHARED_RUN_KEYS}
        shared.update(plant=dict(self.plant), reference=dict(self.reference))
        document = {'/**': {'ros__parameters': shared},
                    self.system.node_name: {'ros__parameters': node}}
        for name, values in self.controllers.items():
            document[name] = {'ros__parameters': dict(values)}
        return _plain(document)


def default_document(system: System) -> dict:
    """
    Return every parameter of ``system`` at its default, in the params-file layout.

    What every node shares (control rate, plant model, reference) sits under
    ``/**``; the plant node's run parameters and each controller's gains under
    their node names.  The files in ``config/`` hold this document.
    """
    run = {p.name: p.default for p in run_params(system) + ros_run_params()
           if p.name not in SHARED_RUN_KEYS}
    shared = {p.name: p.default for p in run_params(system) if p.name in SHARED_RUN_KEYS}
    shared.update(plant={p.name: p.default for p in system.model_params},
                  reference={p.name: p.default for p in system.reference_params})
    document = {'/**': {'ros__parameters': shared},
                system.node_name: {'ros__parameters': run}}
    for name, cls in system.controllers.items():
        if cls.PARAMS:
            document[name] = {'ros__parameters': {p.name: p.default for p in cls.PARAMS}}
    return _plain(document)


def params_file_text(system: System) -> str:
    """Return the text of ``config/<system>.yaml``: :func:`default_document` with a header."""
    import yaml
    name = system.name
    header = (f'# Every parameter of the {name} system at its default (thesis values where the '
              'thesis\n# gives them). Load with: ros2 run smc_control '
              f'{system.node_name} --ros-args --params-file\n# config/{name}.yaml, or '
              f'smc_control simulate --system {name} --params config/{name}.yaml.\n'
              '# Scenario defaults (e.g. the Liu arm for rbf_smc) apply only where this file '
              'is not loaded.\n')
    return header + yaml.safe_dump(default_document(system), sort_keys=False,
                                   default_flow_style=None, width=99)


def _plain(value):
    """Convert tuples to lists recursively, for YAML output."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def flatten(mapping: dict, prefix: str = '') -> dict:
    """Flatten nested dicts to dotted keys, as ROS does with a params file."""
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_params_file(path: str, system: System) -> dict:
    """Return the flattened keys a params file sets for ``system``'s run."""
    try:
        with open_regular(path) as stream:
            text = stream.read(safe_yaml.MAX_BYTES + 1)
        document = safe_yaml.load(text, f'params file {path}') or {}
    except OSError as error:
        raise ConfigError(f'cannot read params file {path}: {error.strerror}') from None
    except NotARegularFile as error:
        raise ConfigError(f'params file {error}') from None
    except safe_yaml.YamlError as error:
        raise ConfigError(str(error)) from None
    return document_keys(document, system, f'params file {path}')


def document_keys(document, system: System, source: str = 'params document') -> dict:
    """Return the flattened keys a params-file document sets for ``system``'s run."""
    if not isinstance(document, dict):
        raise ConfigError(f'{source} must map node names to ros__parameters')
    flat = {}
    node_sections = {'/**', system.node_name, 'reference'} | set(system.controllers)
    for node, section in document.items():
        name = str(node).lstrip('/') or '/**'
        name = '/**' if name == '**' else name
        if name not in node_sections or not isinstance(section, dict):
            continue
        parameters = section.get('ros__parameters') or {}
        if not isinstance(parameters, dict):
            raise ConfigError(f'{source}: {safe_yaml.shown(str(node))}: ros__parameters must '
                              'map names to values')
        values = flatten(parameters)
        if name in ('/**', system.node_name):
            flat.update(values)
        elif name == 'reference':
            flat.update({k if k.startswith('reference.') else f'reference.{k}': v
                         for k, v in values.items()})
        else:
            flat.update({f'{name}.{k}': v for k, v in values.items()})
    return flat


def parse_overrides(pairs: Iterable[str]) -> dict:
    """Parse ``key=value`` strings, values as YAML scalars or lists."""
    flat = {}
    for pair in pairs:
        key, sep, text = pair.partition('=')
        if not sep or not key:
            raise ConfigError(f'--set expects key=value, got {safe_yaml.shown(pair)}')
        try:
            flat[key.strip()] = safe_yaml.load(text, f'--set {key.strip()[:safe_yaml.SHOWN]}')
        except safe_yaml.YamlError as error:
            raise ConfigError(str(error)) from None
    return flat


def declared_keys(system: System) -> list:
    """Return (flattened key, Param) for every key a run of ``system`` accepts."""
    keys = [(p.name, p) for p in run_params(system) + ros_run_params()]
    keys += [(f'plant.{p.name}', p) for p in system.model_params]
    keys += [(f'reference.{p.name}', p) for p in system.reference_params]
    for name, cls in system.controllers.items():
        keys += [(f'{name}.{p.name}', p) for p in cls.PARAMS]
    return keys


def valid_keys(system: System) -> list:
    """Every flattened key a run of ``system`` accepts."""
    return [key for key, _ in declared_keys(system)]


def build(system_name: str, controller: Optional[str] = None,
          params_files: Iterable[str] = (), overrides: Optional[dict] = None,
          documents: Iterable[dict] = (), outside: bool = False) -> RunConfig:
    """
    Resolve defaults, scenario defaults, params files and overrides into a RunConfig.

    ``documents`` are already loaded params-file documents (e.g. from a bag's
    /run_config), applied after the files.  ``outside``: the controller may
    be a node of the ROS graph, not the package's (a ROS run's /run_config).
    """
    try:
        system = get_system(system_name)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    flat = {}
    for path in params_files:
        flat.update(read_params_file(path, system))
    for document in documents:
        flat.update(document_keys(document, system))
    flat.update(overrides or {})
    if controller is None:
        controller = flat.get('controller', run_params(system)[0].default)
    flat['controller'] = controller
    foreign = outside and isinstance(controller, str) and \
        re.fullmatch(CONTROLLER_NAME, controller) is not None
    if not isinstance(controller, str) or controller not in system.controllers and not foreign:
        raise ConfigError(f'unknown controller {safe_yaml.shown(controller)} for '
                          f'{system.name}; valid: '
                          f'{", ".join(system.controllers)}')
    scenario = system.scenarios.get(controller, {})
    sections = {'run': {}, 'plant': dict(scenario.get('plant', {})),
                'reference': dict(scenario.get('reference', {}))}
    if 'initial_state' in scenario:
        sections['run']['initial_state'] = scenario['initial_state']
    per_controller = {name: {} for name in system.controllers}
    for key, value in flat.items():
        head, dot, tail = key.partition('.')
        if not dot:
            sections['run'][key] = value
        elif head in ('plant', 'reference'):
            sections[head][tail] = value
        elif head in per_controller:
            per_controller[head][tail] = value
        else:
            raise ConfigError(f'unknown key {safe_yaml.shown(key)}; valid keys: '
                              f'{", ".join(valid_keys(system))}')
    try:
        plant = resolve(system.model_params, sections['plant'], 'plant')
        system = system.specialize(plant)  # a URDF's joints decide the other sections' sizes
        ros_names = {p.name for p in ros_run_params()}
        ros_run = resolve(ros_run_params(), {k: sections['run'].pop(k) for k in ros_names
                                             if k in sections['run']}, 'run')
        run = resolve(run_params(system), sections['run'], 'run')
        reference = resolve(system.reference_params, sections['reference'], 'reference')
        controllers = {}
        for name, values in per_controller.items():
            declared = {p.name: p for p in system.controllers[name].PARAMS}
            resolve(declared.values(), values, name)
            controllers[name] = {k: declared[k].validate(v) for k, v in values.items()}
        system.build_model(plant)
    except ValueError as error:
        raise ConfigError(f'{error}; see `smc_control simulate --system {system.name} '
                          '--list-keys`') from None
    run['controller'] = controller
    return RunConfig(system, controller, run, plant, reference, controllers, ros_run=ros_run)
