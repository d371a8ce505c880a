"""
Build the ROS 2 interface packages that the ros-jazzy wheels lack (``make install``).

Each folder beside this file holds upstream interface files of one package, with its
package.xml and licence (see README.md here) and a CMakeLists.txt of ours that generates
them with the installable rosidl generators.  A package that can already be imported (a
full ROS install, or an earlier build of the same files) is used as it is; the others are
configured, built and installed into this interpreter's prefix (the venv), all at once.

Usage: python interfaces/build.py [BUILD_DIR]   (default: build/interfaces)
"""

import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

HERE = Path(__file__).resolve().parent
#: written into a package's share folder by this build: the hash of the files it was built from
STAMP = 'smc_control_interfaces.sha256'


def packages():
    """Return the vendored package folders."""
    return sorted(path.parent for path in HERE.glob('*/package.xml'))


def interfaces(package: Path):
    """Return ``(module, name)`` of every interface in ``package`` (``('msg', 'TFMessage')``)."""
    return [(kind, path.stem) for kind in ('msg', 'srv') for path in sorted(
        (package / kind).glob(f'*.{kind}'))]


def source_hash(package: Path) -> str:
    """Hash every file the build reads, so that an edit builds the package again."""
    digest = hashlib.sha256()
    for path in sorted(p for p in package.rglob('*') if p.is_file()):
        digest.update(path.relative_to(package).as_posix().encode() + b'\0')
        digest.update(path.read_bytes())
    digest.update((HERE / 'python_headers.cmake').read_bytes())
    return digest.hexdigest()


def installed(package: Path):
    """
    Say where ``package``'s interfaces import from, or return None when they do not all.

    An earlier build of other files than today's counts as not installed.
    """
    name = package.name
    # in a process of its own, away from this folder (whose package folders would import
    # as namespace packages), so that a package installed a moment ago is seen
    probe = ';'.join([f'import {name}'] + [
        f'from {name}.{kind} import {interface}' for kind, interface in interfaces(package)]
        + [f'print({name}.__file__)'])
    found = subprocess.run([sys.executable, '-c', probe], cwd=sys.prefix,
                           capture_output=True, text=True)
    if found.returncode:
        return None
    stamp = Path(sys.prefix, 'share', name, STAMP)
    if stamp.exists():
        return 'built here' if stamp.read_text().strip() == source_hash(package) else None
    return os.path.dirname(found.stdout.strip())


def environment() -> dict:
    """Return the build's environment: the venv's ament index and tools first."""
    prefix = sys.prefix
    path = os.environ.get('PATH', '')
    return dict(os.environ, AMENT_PREFIX_PATH=prefix, CMAKE_PREFIX_PATH=prefix,
                PATH=f'{os.path.join(prefix, "bin")}{os.pathsep}{path}')


def commands(package: Path, build: Path):
    """Return the configure, build and install commands of ``package``."""
    cmake = shutil.which('cmake') or 'cmake'
    return [
        [cmake, '-S', str(package), '-B', str(build), f'-DCMAKE_INSTALL_PREFIX={sys.prefix}',
         '-DBUILD_TESTING=OFF', f'-DPython3_EXECUTABLE={sys.executable}',
         f'-DCMAKE_PROJECT_INCLUDE={HERE / "python_headers.cmake"}'],
        [cmake, '--build', str(build), '--parallel', str(os.cpu_count() or 1)],
        [cmake, '--install', str(build)],
    ]


def script(package: Path, build: Path) -> str:
    """Return one shell line that runs the commands in turn, stopping at the first failure."""
    return ' && '.join(' '.join(f"'{word}'" for word in command)
                       for command in commands(package, build))


def main(argv=None) -> int:
    """Build what cannot be imported; return the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0] if argv else 'build/interfaces').resolve()
    started, running = time.monotonic(), {}
    for package in packages():
        where = installed(package)
        if where:
            print(f'interfaces: {package.name} is installed ({where})')
            continue
        build = root / package.name
        shutil.rmtree(build, ignore_errors=True)
        build.mkdir(parents=True)
        log = open(build / 'build.log', 'w')
        running[package] = (subprocess.Popen(
            ['sh', '-c', script(package, build)], stdout=log, stderr=subprocess.STDOUT,
            env=environment()), log)
        count = len(interfaces(package))
        print(f'interfaces: building {package.name} ({count} interface{"s" * (count > 1)}, '
              f'log {build / "build.log"})', flush=True)
    failed = 0
    for package, (process, log) in running.items():
        code = process.wait()
        log.close()
        if code:
            failed += 1
            tail = (root / package.name / 'build.log').read_text().splitlines()[-15:]
            print(f'interfaces: {package.name} failed (exit {code}); the log ends:',
                  *tail, sep='\n  ', file=sys.stderr)
            continue
        Path(sys.prefix, 'share', package.name, STAMP).write_text(source_hash(package) + '\n')
        print(f'interfaces: {package.name} built and installed into {sys.prefix} '
              f'({time.monotonic() - started:.0f} s)')
    for package in running:
        if not failed and installed(package) is None:
            print(f'interfaces: {package.name} was built but does not import', file=sys.stderr)
            failed += 1
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
