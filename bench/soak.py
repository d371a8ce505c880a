"""
Soak (not a test): memory of an endless ``arm_sim`` run over real DDS.

Starts ``arm_sim -p duration:=0.0`` (the whole loop in one process, lockstep
as fast as the graph allows, recording to a bag in a temporary directory, as
a user's endless run would), samples the process's resident set size
(VmRSS) every few seconds and prints it with the run's progress; at the end
the plant's own report gives the steps run.  The baseline is the RSS after
the warm-up, measured in the same run: the figure that matters is the
growth per 100,000 steps after it, which an unbounded buffer (one entry per
step) would make grow linearly.

``python bench/soak.py [SECONDS]`` (default 120).
"""

import os
import re
import signal
import subprocess
import sys
import tempfile
import time

BIN = os.path.dirname(sys.executable)
ENV = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
           ROS_DOMAIN_ID=str(40 + os.getpid() % 20), PYTHONUNBUFFERED='1')
WARM_UP = 15.0
SAMPLE_EVERY = 5.0


def rss_mib(pid: int) -> float:
    """Return the process's resident set size [MiB]."""
    with open(f'/proc/{pid}/status') as status:
        for line in status:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    raise RuntimeError('no VmRSS')


def main(seconds: float = 120.0) -> int:
    """Run the soak; print RSS over time and the growth after the warm-up."""
    with tempfile.TemporaryDirectory() as tmp:
        log_path = os.path.join(tmp, 'arm_sim.log')
        with open(log_path, 'w+') as log:
            sim = subprocess.Popen([os.path.join(BIN, 'arm_sim'), '--ros-args', '-p',
                                    'duration:=0.0', '-p', 'real_time_factor:=0.0',
                                    '-p', f'bag:={os.path.join(tmp, "soak")}'],
                                   stdout=log, stderr=subprocess.STDOUT, env=ENV)
            start = time.monotonic()
            samples = []
            try:
                while True:
                    elapsed = time.monotonic() - start
                    if elapsed >= seconds or sim.poll() is not None:
                        break
                    time.sleep(min(SAMPLE_EVERY, seconds - elapsed))
                    elapsed = time.monotonic() - start
                    samples.append((elapsed, rss_mib(sim.pid)))
                    print(f'{elapsed:6.1f} s  RSS {samples[-1][1]:8.1f} MiB  '
                          f'({seconds - elapsed:5.1f} s left)', flush=True)
            finally:
                sim.send_signal(signal.SIGINT)
                sim.wait(timeout=60)
            log.seek(0)
            output = log.read()
    report = re.search(r'(\d+) steps in ([\d.]+) s wall', output)
    if not report or not samples:
        print(output[-2000:])
        return 1
    steps, wall = int(report.group(1)), float(report.group(2))
    warm = [rss for t, rss in samples if t >= WARM_UP] or [samples[-1][1]]
    rate = steps / wall
    grown = warm[-1] - warm[0]
    after_warm_up = max(1.0, rate * (samples[-1][0] - max(WARM_UP, samples[0][0])))
    print(f'\n{steps} steps in {wall:.1f} s ({rate:.0f} steps/s); RSS {samples[0][1]:.1f} MiB '
          f'at {samples[0][0]:.0f} s, {warm[0]:.1f} MiB after the warm-up, {warm[-1]:.1f} MiB '
          f'at the end: {grown:+.2f} MiB, {1e5 * grown / after_warm_up:+.3f} MiB per '
          '100,000 steps')
    return 0


if __name__ == '__main__':
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 120.0))
