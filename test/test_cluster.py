"""Studies in chunks: in one process, on a local Dask cluster, on a real scheduler."""

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from ros_helpers import BIN
from smc_control.cli import main
from smc_control.config import build
from smc_control.loop.batch import simulate_batch
from smc_control.loop.results import merge
from smc_control.studies.cluster import chunk_size, chunks, MAX_CHUNKS, MIN_CHUNK, simulate_study
from smc_control.studies.robustness import sample_plants


def test_chunk_size_depends_on_the_members_alone():
    assert chunk_size(1) == 1 and chunk_size(200) == 200 and chunk_size(MIN_CHUNK) == MIN_CHUNK
    assert chunk_size(1200) == MIN_CHUNK
    assert chunk_size(100_000) == 100_000 // MAX_CHUNKS
    sizes = [len(c) for c in chunks(list(range(1200)), chunk_size(1200))]
    assert sizes == [500, 500, 200]


def test_chunked_study_equals_one_batch():
    config = build('arm', 'smc')
    plants = sample_plants(config, 90, 0.6, seed=4)
    # a bound the worse half of these plants' errors exceeds: some members diverge
    options = {'duration': 0.4, 'metrics_from': 0.2, 'divergence_error': 1.05,
               'envelope_every': 10}
    whole = simulate_batch(config, plants, **options)
    parts = merge([simulate_batch(config, plants[i:i + 25], **options)
                   for i in range(0, 90, 25)])
    assert 0 < whole.diverged.sum() < 90  # the envelope leaves the diverged members out
    for name in ('rmse', 'itae', 'effort_peak', 'chattering', 'diverged', 'diverged_at'):
        assert np.array_equal(getattr(whole, name), getattr(parts, name), equal_nan=True), name
    # minimum and maximum exactly; the mean up to the order of summation
    assert np.array_equal(whole.error_envelope[:, [0, 2]], parts.error_envelope[:, [0, 2]],
                          equal_nan=True)
    np.testing.assert_allclose(whole.error_envelope[:, 1], parts.error_envelope[:, 1],
                               rtol=0, atol=1e-12)
    running = ~whole.diverged
    error = whole.error_envelope[-1]
    assert np.all(error[0] <= error[1]) and np.all(error[1] <= error[2])
    assert running.sum() == whole.envelope_parts[-1, 3, 0]
    assert np.array_equal(simulate_study(None, config, plants, **options).rmse, whole.rmse,
                          equal_nan=True)
    # diverged plants first: the first chunk has no member left, its bounds are NaN
    order = np.argsort(~whole.diverged, kind='stable')
    plants = [plants[i] for i in order]
    assert whole.diverged.sum() >= 25
    whole = simulate_batch(config, plants, **options)
    parts = merge([simulate_batch(config, plants[i:i + 25], **options)
                   for i in range(0, 90, 25)])
    assert np.array_equal(whole.error_envelope[:, [0, 2]], parts.error_envelope[:, [0, 2]],
                          equal_nan=True)
    assert np.isfinite(parts.error_envelope[-1]).all()


def _scheduler(tmp_path, workers):
    """Start `dask scheduler` and ``workers`` `dask worker` processes; return them."""
    address_file = tmp_path / 'scheduler.json'
    scheduler = subprocess.Popen(
        [f'{BIN}/dask', 'scheduler', '--host', '127.0.0.1', '--port', '0',
         '--dashboard-address', '127.0.0.1:0',
         '--scheduler-file', str(address_file)], stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / 'scheduler.log', 'w'))
    deadline = time.monotonic() + 60
    while not address_file.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert address_file.exists(), (tmp_path / 'scheduler.log').read_text()
    address = json.loads(address_file.read_text())['address']
    # no nanny: the worker process is the one a test kills, and nobody restarts it
    started = [subprocess.Popen(
        [f'{BIN}/dask', 'worker', address, '--nthreads', '1', '--no-nanny',
         '--no-dashboard', '--name', f'w{i}'], stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / f'worker{i}.log', 'w')) for i in range(workers)]
    if workers:
        from distributed import Client
        with Client(address, timeout='30s') as client:
            client.wait_for_workers(workers, timeout=60)
    return address, scheduler, started


def _stop(*procs):
    for proc in procs:  # no nanny, no children: nothing to shut down gracefully
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path):
    """Start a real Dask scheduler with two worker processes on localhost."""
    address, scheduler, workers = _scheduler(tmp_path, 2)
    yield address, workers
    _stop(*workers, scheduler)


def test_a_study_gives_the_same_numbers_wherever_it_runs(tmp_path, cluster):
    address, _ = cluster
    robustness = ['robustness', '--system', 'pendulum', '--controller', 'rbf_smc', '--samples',
                  '1100', '--duration', '0.3', '--seed', '3']
    tune = ['tune', '--controller', 'smc', '--duration', '0.2', '--budget', '1500',
            '--samples', '40', '--seed', '2']
    where = {'here': [], 'local': ['--workers', '2'], 'scheduler': ['--scheduler', address]}
    for name, extra in where.items():
        assert main(robustness + extra + ['--json', str(tmp_path / f'r_{name}.json')]) == 0
        assert main(tune + extra + ['--json', str(tmp_path / f't_{name}.json')]) == 0
    texts = {name: (tmp_path / f'r_{name}.json').read_text() for name in where}
    assert texts['here'] == texts['local'] == texts['scheduler']
    summary = json.loads(texts['here'])
    assert len(summary['members']['rmse']) == 1100 and summary['samples'] == 1100
    assert summary['members']['plant'][0] == sample_plants(
        build('pendulum', 'rbf_smc'), 1, 0.2, 3)[0]
    tuned = {name: (tmp_path / f't_{name}.json').read_text() for name in where}
    assert tuned['here'] == tuned['local'] == tuned['scheduler']
    result = json.loads(tuned['here'])
    # 40 plants a gain set: each generation is more than one chunk
    assert result['evaluations'] > MIN_CHUNK and result['after'] <= result['before']


def test_a_worker_killed_mid_study_costs_its_chunks_not_the_study(tmp_path, cluster):
    address, workers = cluster
    # three chunks of 500 arms: the first progress line comes with two still to go
    study = ['robustness', '--controller', 'smc', '--samples', '1500', '--duration', '1.0']
    assert main(study + ['--json', str(tmp_path / 'here.json')]) == 0
    run = subprocess.Popen(
        [f'{BIN}/smc_control'] + study + ['--scheduler', address, '--json',
                                          str(tmp_path / 'cluster.json')],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED='1'))
    lines = []
    for line in run.stderr:  # the first progress line: one chunk is done, five are not
        lines.append(line)
        if line.startswith('monte carlo:'):
            break
    assert not line.startswith('monte carlo: 100.0%'), lines
    workers[0].kill()
    out, err = run.communicate(timeout=300)
    assert run.returncode == 0, ''.join(lines) + err
    assert workers[0].wait(timeout=10) == -signal.SIGKILL
    assert (tmp_path / 'cluster.json').read_text() == (tmp_path / 'here.json').read_text()
    from distributed import Client
    with Client(address, timeout='30s') as client:
        assert len(client.scheduler_info(n_workers=-1)['workers']) == 1


def test_bad_cluster_options_are_one_line_errors(capsys):
    study = ['robustness', '--controller', 'smc', '--samples', '10', '--duration', '0.1']
    assert main(study + ['--workers', '0']) == 2
    assert main(study + ['--workers', '2', '--scheduler', 'tcp://127.0.0.1:1']) == 2
    assert main(study + ['--scheduler', 'not an address']) == 1
    # nothing listens there: refused within --stall-timeout, which bounds the connection too
    assert main(study + ['--scheduler', 'tcp://127.0.0.1:9', '--stall-timeout', '1']) == 1
    errors = capsys.readouterr().err.strip().splitlines()
    messages = [line for line in errors if line.startswith('smc_control robustness:')]
    assert len(messages) == 4, errors
    assert 'cannot reach the Dask scheduler' in messages[-1]


def _study(*extra):
    return subprocess.Popen(
        [f'{BIN}/smc_control', 'robustness', '--controller', 'smc', '--samples', '20',
         '--duration', '0.2'] + list(extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=dict(os.environ, PYTHONUNBUFFERED='1'))


def test_a_scheduler_without_workers_is_waited_for_then_given_up_in_one_line(tmp_path):
    address, scheduler, _ = _scheduler(tmp_path, 0)
    try:
        run = _study('--scheduler', address, '--stall-timeout', '3')
        out, err = run.communicate(timeout=120)
    finally:
        _stop(scheduler)
    assert run.returncode == 1, err
    lines = err.strip().splitlines()
    assert any(line.startswith('waiting for workers: the cluster has none') for line in lines)
    assert lines[-1].startswith('smc_control robustness: no chunk finished in 3 s '
                                '(--stall-timeout); the cluster has 0 worker(s)'), err
    assert 'Traceback' not in err


def test_a_study_whose_every_worker_dies_gives_up_in_one_line(tmp_path):
    # issue 25: after "Lost all workers" a study used to wait forever
    address, scheduler, workers = _scheduler(tmp_path, 1)
    try:
        run = subprocess.Popen(
            [f'{BIN}/smc_control', 'robustness', '--controller', 'smc', '--samples', '1500',
             '--duration', '1.0', '--scheduler', address, '--stall-timeout', '3'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env=dict(os.environ, PYTHONUNBUFFERED='1'))
        lines = []
        for line in run.stderr:  # the first progress line: the worker is at work
            lines.append(line)
            if line.startswith('monte carlo:'):
                break
        workers[0].kill()
        out, err = run.communicate(timeout=120)
    finally:
        _stop(*workers, scheduler)
    assert run.returncode == 1, ''.join(lines) + err
    last = err.strip().splitlines()[-1]
    assert last.startswith('smc_control robustness: no chunk finished in 3 s '
                           '(--stall-timeout); the cluster has 0 worker(s)'), err
    assert 'Traceback' not in err


def test_a_cluster_that_gains_a_worker_in_time_goes_on(tmp_path):
    address, scheduler, _ = _scheduler(tmp_path, 0)
    worker = None
    try:
        run = _study('--scheduler', address, '--stall-timeout', '120')
        for line in run.stderr:
            if line.startswith('waiting for workers'):
                break
        worker = subprocess.Popen([f'{BIN}/dask', 'worker', address, '--nthreads', '1',
                                   '--no-nanny', '--no-dashboard'], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        out, err = run.communicate(timeout=180)
    finally:
        _stop(*([worker] if worker else []), scheduler)
    assert run.returncode == 0, err
    assert 'worker(s) joined; going on' in err and 'RMSE' in out


class FakeScheduler:
    """A TCP peer on localhost that accepts and then stays silent, or sends ``reply``."""

    def __init__(self, reply=None):
        import socket
        import threading
        self.server = socket.create_server(('127.0.0.1', 0))
        self.address = f'tcp://127.0.0.1:{self.server.getsockname()[1]}'
        self.reply, self.connections = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                connection, _ = self.server.accept()
            except OSError:
                return
            self.connections.append(connection)
            if self.reply:
                connection.sendall(self.reply)

    def close(self):
        for connection in self.connections:
            connection.close()
        self.server.close()


@pytest.mark.parametrize('reply, message', [
    (None, 'accepted the connection but did not answer in 4 s'),
    (bytes(range(256)) * 40, 'answered as no Dask scheduler does'),
    # distributed's frame header: the number of frames, then each frame's length (2^62)
    ((1).to_bytes(8, 'little') + (2 ** 62).to_bytes(8, 'little') + b'x' * 64,
     'answered as no Dask scheduler does'),
], ids=['silent', 'garbage', 'huge frame'])
def test_a_peer_that_is_no_scheduler_is_refused_in_one_line(reply, message):
    peer = FakeScheduler(reply)
    try:
        run = _study('--scheduler', peer.address, '--stall-timeout', '2')
        out, err = run.communicate(timeout=120)
    finally:
        peer.close()
    assert run.returncode == 1
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1 and message in lines[0], err
