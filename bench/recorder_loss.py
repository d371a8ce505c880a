"""
Benchmark (not a test): what a separate recorder keeps of a lockstep run on a loaded host.

Each round starts the multi-process layout as ``arm_multi_process.launch.xml
record:=true`` does (``arm_sim -p plant_only:=true``, the reference, the four
arm controllers and the ``recorder``, each a process of its own) for
``DURATION`` simulated seconds, as fast as the graph allows, while
``LOAD`` busy processes share the machine; once with the plant waiting for
the recorder (``wait_for_recorder``) and once without, alternating.  It
prints, per way, the states and commands the recorder's bag holds of the
run's steps.  Usage: ``python bench/recorder_loss.py [ROUNDS]``.
"""

import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import time

BIN = os.path.dirname(sys.executable)
DURATION, LOAD = 2.0, 2


def _busy():
    while True:
        pass


def one_round(wait: bool, bag: str, domain: int):
    """Run the layout once; return (states, commands) the recorder kept."""
    from smc_control.bag.reader import read_run
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))

    def start(*argv):
        return subprocess.Popen([os.path.join(BIN, argv[0]), '--ros-args', *argv[1:],
                                 '--log-level', 'error'], env=env)
    plant = start('arm_sim', '-p', 'plant_only:=true', '-p', f'duration:={DURATION}',
                  '-p', 'real_time_factor:=0.0', '-p', f'wait_for_recorder:={str(wait).lower()}')
    others = [start('reference', '-p', 'system:=arm'), start('recorder', '-p', f'bag:={bag}')]
    others += [start('controller', '-p', 'system:=arm', '-p', f'type:={name}', '-r',
                     f'__node:={name}')
               for name in ('smc', 'rbf_smc', 'computed_torque', 'backstepping')]
    try:
        plant.wait(timeout=300)
    finally:
        for proc in others:
            proc.send_signal(signal.SIGINT)
        for proc in others:
            proc.wait(timeout=60)
    run = read_run(bag)
    return len(run.time), len(run.commands['smc'].time) if 'smc' in run.commands else 0


def main(rounds: int = 5) -> None:
    """Run ``rounds`` rounds of each way under load; print what the recorder kept."""
    load = [multiprocessing.Process(target=_busy, daemon=True) for _ in range(LOAD)]
    for proc in load:
        proc.start()
    kept = {True: [], False: []}
    steps = round(DURATION * 1000)
    try:
        with tempfile.TemporaryDirectory() as directory:
            for index in range(rounds):
                for wait in (False, True):
                    bag = os.path.join(directory, f'{wait}-{index}')
                    kept[wait].append(one_round(wait, bag, 60 + os.getpid() % 30))
                    time.sleep(1.0)  # the last run's participants leave the domain
                print(f'round {index + 1}/{rounds}', file=sys.stderr)
    finally:
        for proc in load:
            proc.terminate()
    print(f'recorder beside a lockstep run of {steps} steps, {LOAD} busy processes on '
          f'{os.cpu_count()} cores, {rounds} runs each: kept (states, smc commands)')
    for wait in (False, True):
        print(f'  wait_for_recorder {str(wait).lower():<5}: {kept[wait]}')


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
