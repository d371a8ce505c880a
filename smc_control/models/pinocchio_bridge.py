"""
Pinocchio's ABA and RNEA as C functions the compiled loop can call (``pinocchio_bridge.cpp``).

numba cannot call Pinocchio's C++ and its Python bindings cost a period more
than the dynamics do, so the compiled loop reaches a URDF arm through a small
C interface, built here with the machine's C++ compiler against the headers
the ``pin`` wheel ships (and ``cmeel-eigen``'s Eigen headers), on a copy of
a model that Python built (:func:`pack`: the numbers ABA and RNEA read,
exactly).  The build is cached per version of the source, the flags and
Pinocchio, and written atomically (``make install`` builds it); where it
cannot be built (no compiler) URDF runs take the numpy loop, with the same
numbers, and one line says why.  :func:`call` is also plain Python (ctypes),
so the functions that use it run uncompiled too.  Importing this module
imports neither Pinocchio nor numba.
"""

import ctypes
import functools
import importlib.util
import os
from pathlib import Path
import sys
import tempfile
import weakref

from ..outputs import cache_folder

SOURCE = Path(__file__).with_suffix('.cpp')
NAME = 'libsmc_pinocchio_bridge.so'
#: about how long the build takes on a 2-core machine [s]
BUILD_SECONDS = 10
#: Pinocchio's own compile definitions (its CMake targets' INTERFACE_COMPILE_DEFINITIONS)
DEFINITIONS = ('PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION', 'BOOST_MPL_LIMIT_LIST_SIZE=30',
               'BOOST_MPL_LIMIT_VECTOR_SIZE=30', 'BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS',
               'BOOST_FUSION_INVOKE_MAX_ARITY=12')
#: the joint kinds the bridge builds, in the order of its ``Kind`` (Pinocchio's names)
KINDS = ('JointModelRX', 'JointModelRY', 'JointModelRZ', 'JointModelRevoluteUnaligned',
         'JointModelPX', 'JointModelPY', 'JointModelPZ', 'JointModelPrismaticUnaligned')


def _prefix() -> Path:
    """Return the cmeel prefix the ``pin`` wheel installed into (its include/ and lib/)."""
    spec = importlib.util.find_spec('pinocchio')
    if spec is None or spec.origin is None:
        raise FileNotFoundError('Pinocchio is not installed (pip install pin)')
    # <prefix>/lib/python3.X/site-packages/pinocchio/__init__.py
    return Path(spec.origin).resolve().parents[4]


def command(output: str) -> list:
    """Return the compiler command that builds the bridge into ``output``."""
    prefix = _prefix()
    return ([os.environ.get('CXX', 'g++'), '-O2', '-std=c++17', '-shared', '-fPIC']
            + [f'-D{d}' for d in DEFINITIONS]
            + [f'-I{prefix / "include"}', f'-I{prefix / "include" / "eigen3"}', str(SOURCE),
               '-o', output, f'-L{prefix / "lib"}', '-lpinocchio_default',
               f'-Wl,-rpath,{prefix / "lib"}'])


def _folder() -> str:
    """Return the cache folder of this version of the bridge (source, command, Pinocchio)."""
    # here, not on every command's start-up path (this module is: urdf_arm imports it)
    import hashlib
    import importlib.metadata
    digest = hashlib.sha256(SOURCE.read_bytes())
    digest.update(' '.join(command(NAME)).encode())
    digest.update(importlib.metadata.version('pin').encode())
    folder = cache_folder('pinocchio_bridge', digest.hexdigest()[:16])
    if not folder:
        raise OSError('no cache folder can be written')
    return folder


def build(stream=None) -> str:
    """
    Return the path of the built bridge, building it first where it is not there yet.

    The library is compiled into a temporary file of the cache folder and
    renamed into place, so that no process loads half a file.  Raises OSError
    (missing compiler, headers or folder) with the compiler's first error line.
    """
    folder = _folder()
    path = os.path.join(folder, NAME)
    if os.path.isfile(path):
        return path
    print(f'smc_control: building the Pinocchio bridge for the compiled loop once for this '
          f'machine, about {BUILD_SECONDS} s (cached in {folder})', file=stream or sys.stderr,
          flush=True)
    import subprocess
    descriptor, partial = tempfile.mkstemp(suffix='.so', dir=folder)
    os.close(descriptor)
    try:
        done = subprocess.run(command(partial), capture_output=True, text=True)
        if done.returncode != 0:
            errors = [line for line in done.stderr.splitlines() if 'error' in line]
            raise OSError(f'the C++ compiler failed: {(errors or [done.stderr.strip()])[0]}')
        os.replace(partial, path)
    finally:
        if os.path.exists(partial):
            os.remove(partial)
    return path


@functools.lru_cache(maxsize=1)
def library():
    """Return the loaded bridge (ctypes), building it if needed; None where it cannot be."""
    try:
        bridge = ctypes.CDLL(build())
    except OSError as error:  # the compiler's own failures are OSErrors here too (build)
        print(f'smc_control: URDF runs take the numpy loop: cannot build the Pinocchio bridge '
              f'({error})', file=sys.stderr, flush=True)
        return None
    handle = ctypes.c_ssize_t  # intptr_t
    bridge.smc_arm_new.restype = handle
    bridge.smc_arm_new.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 7
    bridge.smc_arm_free.restype, bridge.smc_arm_free.argtypes = None, [handle]
    bridge.smc_arm_nv.restype, bridge.smc_arm_nv.argtypes = ctypes.c_int, [handle]
    for function in (bridge.smc_arm_aba, bridge.smc_arm_rnea):
        function.restype = None
        function.argtypes = [handle] + [ctypes.c_void_p] * 4
    return bridge


def address(function) -> float:
    """Return a bridge function's address as the float a compiled-params row holds."""
    return float(ctypes.cast(function, ctypes.c_void_p).value)


def pack(model) -> tuple:
    """
    Return a Pinocchio model as ``smc_arm_new`` reads it: n, then its arrays.

    Per joint: its kind (an index of ``KINDS``), its parent, its axis, its
    placement (rotation row by row, translation) and its inertia (mass, centre
    of mass, rotational inertia in Pinocchio's order); then gravity and armature.
    Raises ValueError for a joint kind the bridge does not build.
    """
    import numpy as np
    kinds, axes, placements, inertias = [], [], [], []
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        if kind not in KINDS:
            raise ValueError(f'the Pinocchio bridge builds no {kind} joint')
        kinds.append(KINDS.index(kind))
        axes.append(model.joints[i].extract().axis if 'Unaligned' in kind else np.zeros(3))
        placement, body = model.jointPlacements[i], model.inertias[i]
        placements.append(np.concatenate((placement.rotation.ravel(), placement.translation)))
        moment = body.inertia[(0, 0, 1, 0, 1, 2), (0, 1, 1, 2, 2, 2)]  # xx xy yy xz yz zz
        inertias.append(np.concatenate(([body.mass], body.lever, moment)))
    integers = [np.array(v, dtype=np.intc) for v in (kinds, list(model.parents)[1:])]
    floats = [np.ascontiguousarray(np.concatenate(v), dtype=float) if len(v) else np.zeros(0)
              for v in (axes, placements, inertias)]
    gravity = np.concatenate((model.gravity.linear, model.gravity.angular))
    return (model.njoints - 1, *integers, *floats, gravity,
            np.ascontiguousarray(model.armature, dtype=float))


class NativeArm:
    """One Pinocchio model and its data on the C++ side, freed with this object."""

    def __init__(self, model):
        """Copy ``model`` (a ``pinocchio.Model``) into the bridge; raise ValueError if refused."""
        bridge = library()
        if bridge is None:
            raise ValueError('the Pinocchio bridge is not built')
        n, *arrays = pack(model)
        self.handle = bridge.smc_arm_new(n, *(a.ctypes.data for a in arrays))
        if not self.handle or bridge.smc_arm_nv(self.handle) != model.nv:
            raise ValueError('the Pinocchio bridge cannot build the model')
        self.aba, self.rnea = address(bridge.smc_arm_aba), address(bridge.smc_arm_rnea)
        weakref.finalize(self, bridge.smc_arm_free, self.handle)


_FUNCTION = ctypes.CFUNCTYPE(None, ctypes.c_ssize_t, *([ctypes.c_void_p] * 4))


def call(function, arm, a, b, c, out) -> None:
    """
    Call bridge function ``function`` (an address) on arm ``arm`` (a handle): out = f(a, b, c).

    a, b, c and out are float64 arrays of the arm's n joints (contiguous).
    Plain Python here; the compiled loop calls the same address directly.
    """
    _FUNCTION(int(function))(int(arm), *(v.ctypes.data for v in (a, b, c, out)))


def main() -> int:
    """``python -m smc_control.models.pinocchio_bridge``: build the bridge now (make install)."""
    import time
    start = time.monotonic()
    folder = _folder()
    built = os.path.isfile(os.path.join(folder, NAME))
    if library() is None:
        return 0  # URDF runs take the numpy loop; library() has said why
    state = 'already built' if built else f'built in {time.monotonic() - start:.1f} s'
    print(f'Pinocchio bridge: {state} ({folder})', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
