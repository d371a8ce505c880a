"""
``python -m smc_control.loop.compiled``: compile both closed loops into numba's cache now.

``make install`` runs it, so that no command compiles on first use; each
loop is compiled once per version of its sources (the cache folder's name).
The single-run loop and the batch loop compile in two processes at once
where the machine has two cores (``python -m smc_control.loop.compiled single``
compiles one of them).
"""

import os
import subprocess
import sys
import time

LOOPS = ('single', 'batch')


def compile_one(name: str) -> str:
    """Run a short run of loop ``name`` on the compiled loop; return what it took."""
    os.environ['SMC_CONTROL_COMPILED'] = '1'
    from . import kernels
    from ..batch import simulate_batch
    from ..single import simulate
    from ...config import build
    config = build('arm', 'smc')
    loop, run = {'single': (kernels.run, lambda: simulate(config, duration=0.01)),
                 'batch': (kernels.run_batch,
                           lambda: simulate_batch(config, [{}, {}], duration=0.01))}[name]
    start = time.monotonic()
    cached = kernels.is_cached(loop)
    run()
    state = 'already cached' if cached else f'compiled in {time.monotonic() - start:.1f} s'
    return f'compiled loop, {name}: {state} ({kernels.FOLDER or "not cached"})'


def main(argv=None) -> int:
    """Compile the loops named in ``argv`` (default: both, side by side on two cores)."""
    names = list(sys.argv[1:] if argv is None else argv) or list(LOOPS)
    unknown = [name for name in names if name not in LOOPS]
    if unknown:
        print(f'unknown loop {unknown[0]!r}: choose from {", ".join(LOOPS)}', file=sys.stderr)
        return 2
    if len(names) == 1 or (os.cpu_count() or 1) < 2:
        for name in names:
            print(compile_one(name), flush=True)
        return 0
    print(f'compiling the closed loops ({", ".join(names)}) side by side, about 20 s',
          flush=True)
    workers = [subprocess.Popen([sys.executable, '-m', __spec__.name.rsplit('.', 1)[0], name])
               for name in names]
    return max(worker.wait() for worker in workers)


if __name__ == '__main__':
    sys.exit(main())
