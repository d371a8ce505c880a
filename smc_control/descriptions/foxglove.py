"""
Foxglove layouts for the plants' bags: the robot in 3D, each joint against its reference.

One layout per plant executable (``foxglove/<executable>.json``, installed
under ``share/smc_control/foxglove/``): a 3D panel following ``base_link``
with the robot from ``/robot_description`` and ``/tf``; a plot of each
joint's position (``/joint_states``) against its reference (``/reference``);
the efforts; the SMC's sliding variables (``/smc/state``); and the plant's
diagnostics.  Written from the systems' descriptors (``make config``), so the
topics and fields are those a recording of that plant has.
"""

import json
import os

#: the scenario each layout is drawn for: (system, params file or None), by executable
PLANTS = {'arm_sim': ('arm', None), 'pendulum_sim': ('pendulum', None),
          'cartpole_sim': ('cartpole', None), 'robot_sim': ('urdf', 'config/ur5e.yaml')}
CONTROLLER = 'smc'


#: topics whose messages carry a header stamp (the simulated time of their step)
STAMPED = ('/joint_states', '/reference')


def _plot(title: str, paths) -> dict:
    return {'title': title, 'paths': [{'value': path, 'enabled': True, 'timestampMethod':
                                       'headerStamp' if path.startswith(STAMPED) else
                                       'receiveTime'} for path in paths],
            'showLegend': True, 'legendDisplay': 'top', 'isSynced': True,
            'xAxisVal': 'timestamp'}


def layout(executable: str, root: str = '.') -> dict:
    """Return the Foxglove layout of plant ``executable`` (paths relative to ``root``)."""
    from .. import config
    system, params = PLANTS[executable]
    cfg = config.build(system, CONTROLLER,
                       params_files=[os.path.join(root, params)] if params else ())
    joints = cfg.system.joint_names
    sliding = [i for i, label in enumerate(cfg.build_controller().labels)
               if label.startswith('s')]
    panels = {
        '3D!robot': {'followTf': 'base_link', 'followMode': 'follow-pose',
                     'scene': {'transforms': {'showLabel': True, 'axisScale': 0.3}},
                     'layers': {'grid': {'layerId': 'foxglove.Grid', 'visible': True,
                                         'frameId': 'base_link', 'size': 4, 'divisions': 8},
                                'urdf': {'layerId': 'foxglove.Urdf', 'visible': True,
                                         'sourceType': 'topic', 'topic': '/robot_description'}},
                     'topics': {'/tf': {'visible': True}}},
        'Plot!positions': _plot('positions [joint units] and their references', [
            path for i, _ in enumerate(joints) for path in (
                f'/joint_states.position[{i}]', f'/reference.points[0].positions[{i}]')]),
        'Plot!efforts': _plot('applied efforts (the effort of each recorded state)',
                              [f'/joint_states.effort[{i}]' for i in range(len(joints))]),
        'Plot!sliding': _plot(f'{CONTROLLER} sliding variables',
                              [f'/{CONTROLLER}/state.data[{i}]' for i in sliding]),
        'DiagnosticSummary!loop': {'topicToRender': '/diagnostics', 'pinnedIds': []},
    }
    return {
        'configById': panels,
        'globalVariables': {}, 'userNodes': {}, 'playbackConfig': {'speed': 1.0},
        'layout': {'direction': 'row', 'splitPercentage': 45, 'first': '3D!robot',
                   'second': {'direction': 'column', 'first': 'Plot!positions',
                              'second': {'direction': 'column', 'first': 'Plot!efforts',
                                         'second': {'direction': 'row',
                                                    'first': 'Plot!sliding',
                                                    'second': 'DiagnosticSummary!loop'}}}},
    }


def write_shipped(directory: str, root: str = '.') -> None:
    """Write every plant's layout into ``directory``, replacing the files there."""
    from ..outputs import write_text
    os.makedirs(directory, exist_ok=True)
    for executable in PLANTS:
        write_text(os.path.join(directory, f'{executable}.json'),
                   json.dumps(layout(executable, root), indent=2) + '\n', force=True)
