"""
The main job (``make demo``): the thesis's claim on its own arm, shown over ROS 2.

On Liu's p-vector arm with friction and disturbance (thesis 3.81 to 3.85, the
arm of 5.1.2), SMC with sign switching drives the arm first; halfway the
plant swaps in RBF-SMC (a swap stated in the run's parameters, ``switch_at``
and ``switch_to``: it lands on that step), whose network starts from the
weights an earlier run learned.  The steps, all under a new ``runs/demo-*``
directory:

1. ``params.yaml``: the run, as a ``--params-file`` anyone can start again;
2. an offline RBF-SMC run of ``WARMUP`` simulated seconds on the same arm
   and reference, started on the reference, which saves its weights to
   ``rbf_smc_weights.npz`` (``rbf_smc.save_weights``);
3. ``arm_sim`` (plant, reference and every arm controller as separate nodes
   over DDS, localhost only, in ``ROS_DOMAIN_ID`` or a domain of its own) for
   10 s in lockstep, its ``rbf_smc`` loading those weights
   (``rbf_smc.weights_file``) and saving what it learned at shutdown
   (``rbf_smc_weights_after.npz``), recorded to ``bag``; the plant activates
   ``rbf_smc`` and deactivates ``smc`` at the step of 5 s;
4. the verdict (``analysis.swap``): chattering and RMSE per joint before and
   after the swap, the figures of the bag in ``figures/`` and the arm moving in
   ``animation.gif`` (``analysis.animate``).
"""

import os
import subprocess
import sys
import time

import yaml

#: simulated seconds of the offline run that trains the RBF-SMC weights
WARMUP = 60.0
#: frames per (simulated) second of the run's animation.gif
ANIMATION_FPS = 10.0
#: the demo's RBF-SMC gains: a stiffer loop and faster learning than the defaults, so that
#: the network's residual error moves the arm less (README, "The main job")
RBF_GAINS = {'kv': [200.0, 200.0], 'lambda': [40.0, 40.0], 'gamma': 300.0}


def demo_document(duration: float, bag: str, weights: str, learned: str = '') -> dict:
    """Return the demo's params-file document (``learned``: where rbf_smc saves at shutdown)."""
    from .systems import ARM
    return {
        '/**': {'ros__parameters': {'plant': dict(ARM.scenarios['rbf_smc']['plant'])}},
        ARM.node_name: {'ros__parameters': {
            'controller': 'smc', 'duration': duration, 'mode': 'lockstep',
            'real_time_factor': 0.0, 'bag': bag,
            'switch_to': 'rbf_smc', 'switch_at': duration / 2}},
        'smc': {'ros__parameters': {'switching': 'sign'}},
        'rbf_smc': {'ros__parameters': dict(RBF_GAINS, weights_file=weights,
                                            save_weights=learned)},
    }


def learn_weights(document: dict, weights: str) -> None:
    """
    Run RBF-SMC offline on the demo's arm for WARMUP seconds, saving its weights.

    The run starts on the reference, as the arm is when the swap comes: the
    network then learns f where it will be used, not during a start-up transient.
    """
    from .config import build
    from .progress import Progress
    from .loop.single import simulate
    overrides = {'rbf_smc.weights_file': '', 'rbf_smc.save_weights': weights}
    start = build('arm', 'rbf_smc', documents=[document], overrides=overrides).trajectory()(0.0)
    overrides['initial_state'] = tuple(start.position) + tuple(start.velocity)
    config = build('arm', 'rbf_smc', documents=[document], overrides=overrides)
    simulate(config, duration=WARMUP, progress=Progress(
        f'learning rbf_smc weights ({WARMUP:g} s offline)', total=WARMUP, unit='sim s'))


def _follow(domain: int, plant, duration: float) -> None:
    """Show the run's progress in simulated time, from /clock, until ``plant`` ends."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from .bag import contract
    from .progress import Progress
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node('demo_progress', context=context)
    now = [0.0]
    node.create_subscription(Clock, 'clock', lambda m: now.__setitem__(
        0, contract.seconds(contract.stamp_ns(m.clock))), 10)
    try:
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        print("simulated time: waiting for the run's /clock (arm_sim starts its nodes, and "
              'they and this process discover each other)', file=sys.stderr, flush=True)
        progress = Progress('simulated time', total=duration, unit='sim s')
        while plant.poll() is None:
            executor.spin_once(timeout_sec=0.1)
            if now[0] > 0.0:  # not 0.0 % until then: the rate is measured from the first line
                progress(min(now[0] / duration, 0.999))
        progress(1.0)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def main(duration: float = 10.0, runs: str = 'runs') -> int:
    """Run the demo; return the exit code."""
    from .analysis.plots import plot_run
    from .analysis.swap import swap_verdict, verdict_lines
    from .bag.reader import read_run
    from .outputs import write_text
    os.makedirs(runs, exist_ok=True)
    directory = os.path.join(runs, time.strftime('demo-%Y%m%d-%H%M%S'))
    os.mkdir(directory)  # a new directory: nothing in it can be overwritten
    bag = os.path.join(directory, 'bag')
    weights = os.path.join(directory, 'rbf_smc_weights.npz')
    learned = os.path.join(directory, 'rbf_smc_weights_after.npz')
    params = os.path.join(directory, 'params.yaml')
    document = demo_document(duration, bag, weights, learned)
    write_text(params, yaml.safe_dump(document, sort_keys=False))
    learn_weights(document, weights)
    domain = int(os.environ.get('ROS_DOMAIN_ID') or 50 + os.getpid() % 40)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    arm_sim = os.path.join(os.path.dirname(sys.executable), 'arm_sim')
    command = [arm_sim, '--ros-args', '--params-file', params, '--log-level', 'warn']
    print(' '.join(command), file=sys.stderr)
    plant = subprocess.Popen(command, env=env)
    try:
        _follow(domain, plant, duration)
        code = plant.wait()
    finally:
        if plant.poll() is None:
            plant.terminate()
            plant.wait()
    if code != 0:
        print(f'arm_sim exited with {code}', file=sys.stderr)
        return code
    run = read_run(bag)
    verdict = swap_verdict(run)
    figures = plot_run(run, os.path.join(directory, 'figures'))
    from .analysis.animate import animate
    from .progress import Progress
    animate(run, os.path.join(directory, 'animation.gif'), fps=ANIMATION_FPS,
            progress=Progress('animating the run'))
    lines = verdict_lines(verdict, run.joint_names)
    write_text(os.path.join(directory, 'verdict.txt'), '\n'.join(lines) + '\n')
    print('\n'.join(lines))
    print(f'\nrun: {directory} (bag, params.yaml, rbf_smc_weights.npz, the weights rbf_smc '
          f'saved at shutdown, verdict.txt, animation.gif, {len(figures)} figures in figures/; '
          f'smc_control analyze {bag} for the full report)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
