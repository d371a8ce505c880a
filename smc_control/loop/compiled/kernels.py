"""
The closed loop of ``single`` and ``batch`` compiled with numba.

The same period as ``plant.closed_loop_step`` and ``PlantIntegrator``: the
controller's law on the sampled state, saturation, the effort held over
``substeps`` classical Runge-Kutta steps, the state checked.  No equation and
no model or law is named here: ``registry.terms``, ``registry.derivative`` and
``registry.law`` turn the codes of :class:`smc_control.loop.compiled.Plan`
into calls of the model's and the controller's own functions, which numba
compiles as they are (``register_jitable``; the dispatch functions are
inlined as ``njit``).  What a model reads of the configuration (its
``configuration_terms``: the arm's four sines and cosines) is evaluated once a
state, for the law's nominal model and the plant's first stage alike.
A batch runs its members in parallel threads (``prange``), each member the
single-run loop plus the metric sums of ``batch.simulate_batch``.  ``sample``
computes a single run's reference (``registry.reference``).
"""

import hashlib
import inspect
import math
import os
from pathlib import Path
import sys
import warnings

from llvmlite import ir
import numba
from numba.extending import intrinsic, overload, register_jitable
import numpy as np

from . import registry
from .registry import EQUATIONS
from ...models import pinocchio_bridge
from ...outputs import cache_folder


def _cache_directory() -> str:
    """
    Return where numba caches the compiled loops: one folder per version of their sources.

    numba checks only the cached function's own file; the equations it calls
    live in other modules, so their text names the folder (under
    ``NUMBA_CACHE_DIR`` if set, else the user's cache).  '' when none is writable.
    """
    digest = hashlib.sha256()
    sources = {__file__} | {inspect.getsourcefile(f) for f in EQUATIONS + registry.DISPATCH}
    for path in sorted(sources):
        digest.update(Path(path).read_bytes())
    return cache_folder('numba', digest.hexdigest()[:16], os.environ.get('NUMBA_CACHE_DIR'))


# numba's inliner trips a self-check of its own ("not in scope") on a variable reassigned
# in a branch, as accelerations() does; the compiled code is right (tests compare it)
warnings.filterwarnings('ignore', category=numba.errors.NumbaIRAssumptionWarning)
for _function in EQUATIONS:
    register_jitable(inline='always')(_function)


@intrinsic
def _call_bridge(typingctx, function, arm, a, b, c, out):
    """Call the C function at address ``function``: f(arm, a, b, c, out), pointers as ints."""
    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [ir.IntType(64)] + [pointer] * 4)
        target = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(target, [args[1]] + [builder.inttoptr(v, pointer) for v in args[2:]])
        return context.get_dummy_value()
    return numba.types.void(numba.types.int64, numba.types.int64,
                            *([numba.types.uintp] * 4)), codegen


# pinocchio_bridge.call compiled: the bridge's address is data, so the cache holds
@overload(pinocchio_bridge.call, inline='always')
def _call(function, arm, a, b, c, out):
    def call(function, arm, a, b, c, out):
        _call_bridge(np.int64(function), np.int64(arm), a.ctypes.data, b.ctypes.data,
                     c.ctypes.data, out.ctypes.data)
    return call


#: where the compiled loops are cached ('' where no folder is writable)
FOLDER = _cache_directory()
# numba reads its cache folder when a function is decorated: this module's own, then back
_numba_cache, numba.config.CACHE_DIR = numba.config.CACHE_DIR, FOLDER
# numpy's error model: a division by zero gives inf or NaN, as in the numpy loop
# the loops allocate nothing (their scratch is ``work``) and run without numba's reference
# counting (``_nrt=False``, an option of numba's own tests; numba is pinned): each array an
# inlined call binds otherwise costs an atomic increment and decrement, several times a period
_loop = numba.njit(cache=bool(FOLDER), nogil=True, error_model='numpy', _nrt=False)
_inline = numba.njit(cache=bool(FOLDER), nogil=True, error_model='numpy', inline='always')
# inlined by numba's untyped inliner: the typed one (register_jitable's) grew the compile
# time several times over when its functions call each other a few levels deep
_reference, _terms, _derivative, _law = (_inline(function) for function in registry.DISPATCH)


@_loop
def sample(kind, params, times, rp, rv, ra):
    """Write the reference at ``times`` into rows of rp, rv, ra, as ``Trajectory.sample``."""
    for k in range(times.shape[0]):
        for j in range(rp.shape[1]):
            rp[k, j], rv[k, j], ra[k, j] = _reference(kind, times[k], params[j])


@_inline
def _hold(model, t0, x, c, effort, p, dt, substeps, k1, k2, k3, k4, stage):
    """
    Advance x by one control period: ``substeps`` RK4 steps with the effort held.

    c holds the model's terms of x (``registry.terms``), which the law read
    too: the first stage reuses them.
    """
    h = dt / substeps
    half, sixth = 0.5 * h, h / 6.0
    for j in range(substeps):
        t = t0 + j * h
        if j > 0:
            c = _terms(model, x)
        _derivative(model, t, x, c, effort, p, k1)
        _stage(stage, x, half, k1)
        c = _terms(model, stage)
        _derivative(model, t + half, stage, c, effort, p, k2)
        _stage(stage, x, half, k2)
        c = _terms(model, stage)
        _derivative(model, t + half, stage, c, effort, p, k3)
        _stage(stage, x, h, k3)
        c = _terms(model, stage)
        _derivative(model, t + h, stage, c, effort, p, k4)
        _advance(x, sixth, k1, k2, k3, k4)


@_inline
def _stage(out, x, step, rate):
    """Write x + step rate into out (an RK4 stage's state)."""
    n = x.shape[0]
    # the analytic models' sizes (4 and 2) as constants: their loops unroll, where a size
    # known only at run time costs the compiled loop's period several per cent
    if n == 4:
        _scaled_sum(out, x, step, rate, 4)
    elif n == 2:
        _scaled_sum(out, x, step, rate, 2)
    else:
        _scaled_sum(out, x, step, rate, n)


@_inline
def _scaled_sum(out, x, step, rate, n):
    """Write x + step rate into the first n entries of out."""
    for i in range(n):
        out[i] = x[i] + step * rate[i]


@_inline
def _advance(x, sixth, k1, k2, k3, k4):
    """Advance x by one RK4 step from its four rates (sizes as in ``_stage``)."""
    n = x.shape[0]
    if n == 4:
        _weighted_sum(x, sixth, k1, k2, k3, k4, 4)
    elif n == 2:
        _weighted_sum(x, sixth, k1, k2, k3, k4, 2)
    else:
        _weighted_sum(x, sixth, k1, k2, k3, k4, n)


@_inline
def _weighted_sum(x, sixth, k1, k2, k3, k4, n):
    """Add sixth (k1 + 2 k2 + 2 k3 + k4) to the first n entries of x."""
    for i in range(n):
        x[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


# a function of its own, called: the continuous loop's four stages would otherwise each
# inline every law and model, and compiling the single-run loop took about twice as long
@_loop
def _rate(model, law, named, t, x, p, nominal, gains, state, rp, rv, ra, row, dt, limits,
          u, effort, internals, acc, joint_gains, out):
    """Write dx/dt at (t, x) with the law evaluated there (row ``row``: the reference at t)."""
    c = _terms(model, x)
    _law(law, model, x, c, rp, rv, ra, row, gains, named, nominal, state, dt, u, internals, 0,
         acc, joint_gains)
    for i in range(u.shape[0]):
        effort[i] = _saturated(u[i], limits[i])
    _derivative(model, t, x, c, effort, p, out)


@_inline
def _hold_evaluated(model, law, named, t0, x, p, nominal, gains, state, rp, rv, ra, index,
                    dt, substeps, limits, u, effort, internals, acc, joint_gains, k1, k2, k3,
                    k4, stage):
    """
    Advance x by one period of the continuous loop: the law evaluated at every RK4 stage.

    ``_hold``'s stages, each with its own effort; the reference rows count half
    steps from ``index`` (``plant.stage_times``).  Only laws of the state alone
    run here (``Controller.stateless``), so ``state`` is read, never carried on.
    """
    h = dt / substeps
    half, sixth = 0.5 * h, h / 6.0
    for j in range(substeps):
        t, i = t0 + j * h, index + 2 * j
        _rate(model, law, named, t, x, p, nominal, gains, state, rp, rv, ra, i, dt,
              limits, u, effort, internals, acc, joint_gains, k1)
        _stage(stage, x, half, k1)
        _rate(model, law, named, t + half, stage, p, nominal, gains, state, rp, rv, ra, i + 1,
              dt, limits, u, effort, internals, acc, joint_gains, k2)
        _stage(stage, x, half, k2)
        _rate(model, law, named, t + half, stage, p, nominal, gains, state, rp, rv, ra, i + 1,
              dt, limits, u, effort, internals, acc, joint_gains, k3)
        _stage(stage, x, h, k3)
        _rate(model, law, named, t + h, stage, p, nominal, gains, state, rp, rv, ra, i + 2, dt,
              limits, u, effort, internals, acc, joint_gains, k4)
        _advance(x, sixth, k1, k2, k3, k4)


@_inline
def _saturated(u, limit):
    """Return u clipped to +-limit, NaN kept (as ``simulation.saturate``)."""
    return np.minimum(np.maximum(u, -limit), limit)


@_inline
def _within(x, limit):
    """Return whether every |x_i| <= limit (false for NaN)."""
    for value in x:
        if not abs(value) <= limit:
            return False
    return True


#: rows of the ``work`` scratch array the loops take: u, effort, acc, joint gains, the four
#: RK4 rates and the stage state, the internals of a continuous loop's stages
WORK_ROWS = 10


@_inline
def _rows(work, n_states, n_inputs, n_joints, named, n_internals):
    """Return the scratch rows of ``work`` (``WORK_ROWS`` rows, wide enough for each)."""
    return (work[0, :n_inputs], work[1, :n_inputs], work[2, :n_joints], work[3, :max(named, 1)],
            work[4, :n_states], work[5, :n_states], work[6, :n_states], work[7, :n_states],
            work[8, :n_states], work[9:10, :n_internals])


@_loop
def run(model, law, named, first, last, x, state, plant, nominal, gains, rp, rv, ra, dt,
        substeps, limits, state_limit, states, commands, efforts, internals, stride,
        work):
    """
    Run control periods first..last-1 of one run, logging every period.

    ``stride`` 1 holds the law over each period; 2 ``substeps`` is the
    continuous loop, whose reference rows are every half RK4 step.  ``work``
    is scratch (``WORK_ROWS`` rows).
    Return (0, last), or (1, k) when the command of period k is not finite,
    or (2, k) when the state left the bounds after period k (x holds it).
    """
    n_states, n_inputs = x.shape[0], commands.shape[1]
    u, effort, acc, joint_gains, k1, k2, k3, k4, stage, scratch = _rows(
        work, n_states, n_inputs, rp.shape[1], named, internals.shape[1])
    for k in range(first, last):
        t, row = k * dt, k * stride
        for i in range(n_states):
            states[k, i] = x[i]
        c = _terms(model, x)
        _law(law, model, x, c, rp, rv, ra, row, gains, named, nominal, state, dt, u, internals,
             k, acc, joint_gains)
        total = 0.0
        for i in range(n_inputs):
            total += u[i]
        if not math.isfinite(total):
            return 1, k
        for i in range(n_inputs):
            commands[k, i] = u[i]
            effort[i] = _saturated(u[i], limits[i])
            efforts[k, i] = effort[i]
        if stride == 1:
            _hold(model, t, x, c, effort, plant, dt, substeps, k1, k2, k3, k4, stage)
        else:
            _hold_evaluated(model, law, named, t, x, plant, nominal, gains, state, rp, rv,
                            ra, row, dt, substeps, limits, u, effort, scratch, acc,
                            joint_gains, k1, k2, k3, k4, stage)
        if not _within(x, state_limit):
            return 2, k
    return 0, last


@_loop  # called, not inlined, by the parallel loop ``_members``: see its docstring
def _member(b, model, law, named, first, last, x, state, plant, nominal, gains, rp, rv, ra, dt,
            substeps, limits, state_limit, metrics_first, divergence_error,
            envelope_every, retired, retired_at, sums, previous, envelope, running, record,
            states, efforts, work):
    """Run control periods first..last-1 of member b, as ``_members`` describes."""
    n_states, n_joints, n_inputs = x.shape[1], rp.shape[1], previous.shape[1]
    t_first = metrics_first * dt
    xb, gb, sb, pb, nb = x[b], gains[b], state[b], plant[b], nominal[b]  # its rows, once
    u, effort, acc, joint_gains, k1, k2, k3, k4, stage, internals = _rows(
        work[b], n_states, n_inputs, n_joints, named, n_joints)
    error = work[b, WORK_ROWS, :n_joints]
    squared, weighted = sums[b, 0], sums[b, 1]
    first_sq, last_sq, last_weighted = sums[b, 2], sums[b, 3], sums[b, 4]
    peak, variation = sums[b, 5, :n_inputs], sums[b, 6, :n_inputs]
    for k in range(first, last):
        t = k * dt
        for i in range(n_joints):
            error[i] = rp[k, i] - xb[i]
        if envelope_every > 0 and k % envelope_every == 0:
            for i in range(n_joints):  # element by element: an array copy needs NRT
                envelope[k // envelope_every, b, i] = error[i]
            running[k // envelope_every, b] = not retired[b]
        if retired[b]:  # frozen at zero with zero effort: nothing to integrate or count
            if record:
                for i in range(n_states):
                    states[k, b, i] = 0.0
                for i in range(n_inputs):
                    efforts[k, b, i] = 0.0
            continue
        c = _terms(model, xb)
        _law(law, model, xb, c, rp, rv, ra, k, gb, named, nb, sb, dt, u, internals, 0, acc,
             joint_gains)
        for i in range(n_inputs):
            effort[i] = _saturated(u[i], limits[i])
        if record:
            for i in range(n_states):
                states[k, b, i] = xb[i]
            for i in range(n_inputs):
                efforts[k, b, i] = effort[i]
        _hold(model, t, xb, c, effort, pb, dt, substeps, k1, k2, k3, k4, stage)
        if k >= metrics_first:
            for i in range(n_joints):
                square = error[i] * error[i]
                if k == metrics_first:
                    first_sq[i] = square
                squared[i] += square
                weighted[i] += (t - t_first) * abs(error[i]) * dt
            for i in range(n_inputs):
                peak[i] = np.maximum(peak[i], abs(effort[i]))
                if k > metrics_first:
                    variation[i] += abs(effort[i] - previous[b, i])
                previous[b, i] = effort[i]
        # retired where the state left its bounds or the error diverged
        inside = _within(xb, state_limit)
        for i in range(n_joints):
            inside &= abs(error[i]) <= divergence_error
        if not inside:
            retired[b], retired_at[b] = True, t
            for i in range(n_states):
                xb[i] = 0.0
    # the last counted period's terms, once (a retired member's metrics are NaN)
    if first < last and last - 1 >= metrics_first and not retired[b]:
        for i in range(n_joints):
            last_sq[i] = error[i] * error[i]
            last_weighted[i] = ((last - 1) * dt - t_first) * abs(error[i])


def _members(model, law, named, first, last, x, state, plant, nominal, gains, rp, rv, ra, dt,
             substeps, limits, state_limit, metrics_first, divergence_error,
             envelope_every, retired, retired_at, sums, previous, envelope, running, record,
             states, efforts, work):
    """
    Run control periods first..last-1 of every member, as ``batch.simulate_batch`` does.

    Per member b: sums[b] holds the squared error, the ITAE sum, the first and
    last squared errors and the last weighted error (one row of n_joints each),
    then the peak effort and the effort's variation (one row of n_inputs
    each); ``previous`` the last counted effort.  Periods k >= metrics_first
    count.  envelope[e, b] is the error at envelope sample e, running[e, b]
    whether the member still ran.  work[b] is member b's scratch
    (``WORK_ROWS`` rows; the last holds its tracking error).  Each member's
    periods are a function of their own (``_member``), called: the parallel
    loop around them compiles the faster for it.
    """
    for b in numba.prange(x.shape[0]):
        # the index as one type: prange's is int64 where typed and uint64 where run, and
        # each would compile a ``_member`` of its own
        _member(np.int64(b), model, law, named, first, last, x, state, plant, nominal, gains,
                rp, rv, ra, dt, substeps, limits, state_limit, metrics_first,
                divergence_error, envelope_every, retired, retired_at, sums, previous,
                envelope, running, record, states, efforts, work)


#: the batch loop, members spread over numba's threads (``numba.set_num_threads``)
run_batch = numba.njit(cache=bool(FOLDER), nogil=True, parallel=True, error_model='numpy',
                       _nrt=False)(_members)

numba.config.CACHE_DIR = _numba_cache

#: about how long compiling each loop takes on a 2-core machine [s] (``make install`` prints it)
COMPILE_SECONDS = {'run': 20, '_members': 20}
_announced = set()


def is_cached(loop) -> bool:
    """Return whether numba's cache holds machine code of ``loop`` (an index file is there)."""
    try:
        return os.path.isfile(loop._cache._cache_file._index_path)
    except AttributeError:  # no cache (no writable folder), or another numba's internals
        return False


def announce(loop, stream=None) -> None:
    """Say once per process, in one line, that ``loop`` must be compiled before it runs."""
    name = loop.py_func.__name__
    if name in _announced:
        return
    _announced.add(name)
    if is_cached(loop):
        return
    if FOLDER:
        text = f'once for this machine, about {COMPILE_SECONDS[name]} s (cached in {FOLDER})'
    else:
        text = f'about {COMPILE_SECONDS[name]} s (no writable cache folder: once per process)'
    print(f'smc_control: compiling the closed loop {text}', file=stream or sys.stderr,
          flush=True)
