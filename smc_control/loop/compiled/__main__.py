"""
``python -m smc_control.loop.compiled``: compile both closed loops into numba's cache now.

``make install`` runs it, so that no command compiles on first use; each
loop is compiled once per version of its sources (the cache folder's name).
"""

import os
import sys
import time


def main() -> int:
    """Run a short single run and a short batch on the compiled loop, saying how long each took."""
    os.environ['SMC_CONTROL_COMPILED'] = '1'
    from . import kernels
    from ..batch import simulate_batch
    from ..single import simulate
    from ...config import build
    config = build('arm', 'smc')
    for name, loop, run in (('single run', kernels.run, lambda: simulate(config, duration=0.01)),
                            ('batch', kernels.run_batch,
                             lambda: simulate_batch(config, [{}, {}], duration=0.01))):
        start = time.monotonic()
        cached = kernels.is_cached(loop)
        run()
        state = 'already cached' if cached else f'compiled in {time.monotonic() - start:.1f} s'
        print(f'compiled loop, {name}: {state} ({kernels.FOLDER or "not cached"})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
