r"""The compiled plant step: one control period of the simulation in C++.

The Python loop (:func:`dsc_framework.simulation.simulate`) spends most of its time
outside Pinocchio: numpy calls on 3- and 6-vectors, the grasp solve in Python
arithmetic, and the call overhead of four plant evaluations per tick. This
module compiles ``plant_step.cpp`` — the same plant (eq. 8 by ABA, the grasp
of eq. 3-7 and its "actual" load relation in closed form, RK4 with the torque
held) on Pinocchio's C++ API, and the contact plant's twin (``contact.hpp``:
:class:`~dsc_framework.physics.contact.ContactPlant`'s formulas on Pinocchio's
C++ constraint models and solvers, stepped by
:class:`~dsc_framework.simulation.contact_stepper.ContactStepper`) — and the loop calls it once per tick through
:class:`NativeStepper`, the same :class:`~dsc_framework.simulation.stepper.PlantStepper`
interface as the Python engine's. The built-in controllers' laws have compiled
twins (``controllers.hpp``), and for them the whole loop runs in C++
(``loop.hpp``, many ticks per call: ``simulate(loop=...)``); other controllers
stay in Python. (Our design; ``tests/simulation/test_native.py`` checks the two
engines agree run by run, ``tests/simulation/test_native_twins.py`` and
``test_native_laws.py`` law by law, ``test_compiled_loop.py`` the two loops.)

It is built on first use with the machine's C++ compiler against the headers
and libraries of the installed ``pin`` wheel (Eigen's headers come from the
``cmeel-eigen`` package), and cached in ``$DSC_FRAMEWORK_CACHE`` or
``~/.cache/dsc_framework`` under a key of the source, the Pinocchio build and
the Python version. ``dsc-sim build-native`` builds it ahead of time.

A cache entry is trusted only if it matches the SHA-256 recorded beside it
(``<module>.sha256``, written after a build whose module imported in a child
process). An entry that does not match (truncated, overwritten, another
library copied in) is removed and rebuilt; an entry without a checksum is
first imported in a child process. A cache that cannot be written makes the
native engine unavailable (engine "auto": the Python loop with one warning).
The compiler is ``$CXX`` (default ``g++``).

Engines (``engine=`` of :func:`dsc_framework.simulation.simulate`, ``--engine`` of the
CLI; the default is ``$DSC_FRAMEWORK_ENGINE`` or "auto"):

* ``"native"`` — the compiled step; :class:`NativeUnavailable` if it cannot be built;
* ``"python"`` — the pure-Python loop (the reference implementation);
* ``"auto"`` — native when it can be built, otherwise Python with one
  :class:`NativeUnavailableWarning` saying why.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

from ...errors import InputError, NativeUnavailable
from ...fileio import atomic_path, atomic_write_text
from .stepper import NativeInverseDynamics, NativeStepper

__all__ = [
    "ENGINES",
    "NativeUnavailable",
    "NativeUnavailableWarning",
    "build",
    "load",
    "resolve_engine",
    "default_engine",
    "cache_dir",
    "module_path",
    "checksum_path",
    "NativeStepper",
    "NativeInverseDynamics",
]

#: The simulation engines.
ENGINES = ("auto", "native", "python")

SOURCE = Path(__file__).with_name("plant_step.cpp")
_MODULE = "_dsc_native"
# Pinocchio's interface definitions (its CMake target's INTERFACE_COMPILE_DEFINITIONS).
_DEFINES = [
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
]
# No -march=native: Eigen's alignment must match the one the pin wheel was built with.
_FLAGS = ["-O2", "-DNDEBUG", "-std=c++17", "-shared", "-fPIC", "-w"]

_lock = threading.Lock()
_loaded: ModuleType | None = None
_failure: str | None = None
_warned = False


class NativeUnavailableWarning(UserWarning):
    """Engine "auto" fell back to the Python loop (the message says why)."""


def default_engine() -> str:
    """The engine used when none is given: ``$DSC_FRAMEWORK_ENGINE`` or "auto"."""
    engine = os.environ.get("DSC_FRAMEWORK_ENGINE", "auto").strip().lower() or "auto"
    if engine not in ENGINES:
        raise InputError(f"DSC_FRAMEWORK_ENGINE={engine!r} is not an engine; valid engines: {list(ENGINES)}")
    return engine


def cache_dir() -> Path:
    """Where built modules are kept: ``$DSC_FRAMEWORK_CACHE`` or ``~/.cache/dsc_framework``."""
    env = os.environ.get("DSC_FRAMEWORK_CACHE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = str(Path.home() / ".cache")
        except RuntimeError:  # no home directory (e.g. a bare environment): the temporary folder
            base = str(Path(tempfile.gettempdir()) / f"dsc_framework-{os.getuid() if hasattr(os, 'getuid') else 0}")
    return Path(base) / "dsc_framework"


def _prefix() -> Path:
    """The cmeel prefix of the installed pin wheel (its include/ and lib/)."""
    import pinocchio as pin

    here = Path(pin.__file__).resolve()
    for parent in here.parents:
        if (parent / "include" / "pinocchio").is_dir() and (parent / "lib").is_dir():
            return parent
    raise NativeUnavailable(
        f"Pinocchio's C++ headers were not found above {here} (the pin wheel from PyPI ships them in "
        "cmeel.prefix/include); install pin from PyPI or use engine 'python'"
    )


def _eigen_include(prefix: Path) -> Path:
    for cand in (prefix / "include" / "eigen3", Path("/usr/include/eigen3"), Path("/usr/local/include/eigen3")):
        if (cand / "Eigen" / "Core").is_file():
            return cand
    raise NativeUnavailable(
        "Eigen's headers were not found (looked in the pin wheel's prefix and /usr/include/eigen3); "
        "`pip install cmeel-eigen` provides them, or use engine 'python'"
    )


def _library(prefix: Path, stem: str) -> None:
    if not any((prefix / "lib").glob(f"lib{stem}.so*")):
        raise NativeUnavailable(f"lib{stem}.so is not in {prefix / 'lib'}; use engine 'python'")


def _command(out: Path) -> list[str]:
    prefix = _prefix()
    eigen = _eigen_include(prefix)
    py_include = Path(sysconfig.get_paths()["include"])
    if not (py_include / "Python.h").is_file():
        raise NativeUnavailable(f"Python's headers (Python.h) are not in {py_include}; use engine 'python'")
    boost_python = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
    for stem in ("pinocchio_default", boost_python):
        _library(prefix, stem)
    cxx = os.environ.get("CXX", "g++")
    if shutil.which(cxx) is None:
        raise NativeUnavailable(f"no C++ compiler: {cxx!r} is not on PATH (set CXX, or use engine 'python')")
    lib = prefix / "lib"
    return [
        cxx,
        *_FLAGS,
        *(f"-D{d}" for d in _DEFINES),
        f"-I{prefix / 'include'}",
        f"-I{eigen}",
        f"-I{py_include}",
        str(SOURCE),
        "-o",
        str(out),
        f"-L{lib}",
        "-lpinocchio_default",
        f"-l{boost_python}",
        f"-Wl,-rpath,{lib}",
    ]


def _key() -> str:
    import pinocchio as pin

    h = hashlib.sha256()
    for path in (SOURCE, *sorted(SOURCE.parent.glob("*.hpp"))):  # the source and the headers beside it
        h.update(path.read_bytes())
    h.update(repr((pin.__version__, str(_prefix()), sys.version, sysconfig.get_config_var("EXT_SUFFIX"))).encode())
    h.update(repr((_FLAGS, _DEFINES, os.environ.get("CXX", "g++"))).encode())
    return h.hexdigest()[:16]


def module_path() -> Path:
    """Where the built module for this installation lives (it may not exist yet)."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    return cache_dir() / "native" / _key() / f"{_MODULE}{suffix}"


@contextlib.contextmanager
def _file_lock(path: Path):  # type: ignore[no-untyped-def]
    """An exclusive lock between processes (sweep workers building at once)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        try:
            import fcntl

            fcntl.flock(fh, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - not POSIX: no lock
            pass
        yield


def checksum_path(path: Path) -> Path:
    """Where the SHA-256 of a built module is kept (beside it)."""
    return path.with_name(path.name + ".sha256")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# Imported in a child process first: a corrupt library may crash the importer
# (SIGBUS, SIGILL) instead of raising ImportError.
_CHECK = (
    "import sys, importlib.machinery as m, importlib.util as u, pinocchio\n"
    "loader = m.ExtensionFileLoader(sys.argv[1], sys.argv[2])\n"
    "mod = u.module_from_spec(u.spec_from_file_location(sys.argv[1], sys.argv[2], loader=loader))\n"
    "loader.exec_module(mod)\n"
    "mod.NativePlant, mod.twin_forces\n"
)


def _imports_in_child(path: Path) -> str | None:
    """None if ``path`` imports as the module in a fresh interpreter, else why not."""
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _CHECK, _MODULE, str(path)], capture_output=True, text=True, timeout=300
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return f"the import check could not run: {exc}"
    if proc.returncode == 0:
        return None
    last = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
    return last if proc.returncode > 0 else f"the importing process died with signal {-proc.returncode}"


def _entry_problem(path: Path) -> str | None:
    """None if the cached module at ``path`` can be loaded, else what is wrong with it."""
    recorded = checksum_path(path)
    if recorded.is_file():
        if recorded.read_text().strip() == _sha256(path):
            return None
        return "it does not match its recorded SHA-256 (truncated or overwritten)"
    problem = _imports_in_child(path)
    if problem is None:
        with contextlib.suppress(OSError):  # a read-only cache: checked again next time
            atomic_write_text(recorded, _sha256(path) + "\n")
        return None
    return f"it does not import: {problem}"


def _discard(path: Path, problem: str) -> None:
    """Remove a bad cache entry (NativeUnavailable if it cannot be removed)."""
    try:
        for p in (path, checksum_path(path)):
            p.unlink(missing_ok=True)
    except OSError as exc:
        raise NativeUnavailable(
            f"the cached module {path} is unusable ({problem}) and cannot be removed: {exc}"
        ) from exc
    print(f"dsc_framework: removed the cached module {path}: {problem}", file=sys.stderr, flush=True)


def build(*, force: bool = False, verbose: bool = True) -> Path:
    """Compile the plant step if the cache has no good entry; return the module's path.

    Raises :class:`NativeUnavailable` with the reason (no compiler, headers
    missing, the compiler's last lines of output, a cache that cannot be
    written) if it cannot be built.
    """
    out = module_path()
    try:
        return _build(out, force, verbose)
    except OSError as exc:
        raise NativeUnavailable(
            f"the native module cache {out.parent} cannot be written ({exc}); set DSC_FRAMEWORK_CACHE "
            "to a writable folder, or use engine 'python'"
        ) from exc


def _build(out: Path, force: bool, verbose: bool) -> Path:
    if out.is_file() and not force:
        problem = _entry_problem(out)
        if problem is None:
            return out
        _discard(out, problem)
    with _file_lock(out.parent / ".lock"):
        if out.is_file() and not force and checksum_path(out).is_file():  # built by another process meanwhile
            return out
        with atomic_path(out, suffix=".so") as tmp:
            cmd = _command(tmp)
            if verbose:
                print(
                    f"dsc_framework: compiling the native plant step once (about 2-4 minutes) into {out.parent}",
                    file=sys.stderr,
                    flush=True,
                )
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                log = out.parent / "build.log"
                log.write_text(" ".join(cmd) + "\n\n" + proc.stdout + proc.stderr)
                tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-8:])
                raise NativeUnavailable(
                    f"compiling {SOURCE.name} failed (exit {proc.returncode}; full log: {log}):\n{tail}"
                )
            problem = _imports_in_child(tmp)
            if problem is not None:
                raise NativeUnavailable(f"the module built from {SOURCE.name} does not import: {problem}")
            digest = _sha256(tmp)
        atomic_write_text(checksum_path(out), digest + "\n")
        if verbose:
            print(f"dsc_framework: built {out.name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return out


def _import(path: Path) -> ModuleType:
    import pinocchio  # noqa: F401 - registers the Model type the module's functions take

    loader = importlib.machinery.ExtensionFileLoader(_MODULE, str(path))
    spec = importlib.util.spec_from_file_location(_MODULE, str(path), loader=loader)
    if spec is None:  # pragma: no cover - a file path always gives a spec
        raise NativeUnavailable(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    try:
        loader.exec_module(module)
    except ImportError as exc:
        raise NativeUnavailable(f"the built module {path} does not load: {exc}") from exc
    return module


def load(*, build_if_missing: bool = True, verbose: bool = True) -> ModuleType:
    """The compiled module (built first if needed, a bad cache entry replaced);
    :class:`NativeUnavailable` if it cannot be."""
    global _loaded, _failure
    with _lock:
        if _loaded is not None:
            return _loaded
        if _failure is not None:
            raise NativeUnavailable(_failure)
        try:
            path = module_path()
            if path.is_file():
                problem = _entry_problem(path)
                if problem is not None:
                    _discard(path, problem)
            if not path.is_file():
                if not build_if_missing:
                    raise NativeUnavailable(f"the native plant step is not built (run `dsc-sim build-native`): {path}")
                path = build(verbose=verbose)
            _loaded = _import(path)
        except NativeUnavailable as exc:
            if build_if_missing:
                _failure = str(exc)  # do not retry a failed build in every run
            raise
        except OSError as exc:
            _failure = f"the native module cache cannot be read ({exc}); use engine 'python'"
            raise NativeUnavailable(_failure) from exc
        return _loaded


def resolve_engine(engine: str | None, *, verbose: bool = True) -> tuple[str, Any]:
    """("native", module) or ("python", None) for an engine name (None: :func:`default_engine`);
    ``verbose``: say on stderr when the module is being compiled."""
    global _warned
    name = default_engine() if engine is None else str(engine).strip().lower()
    if name not in ENGINES:
        raise InputError(f"unknown engine {engine!r}; valid engines: {list(ENGINES)}")
    if name == "python":
        return "python", None
    try:
        return "native", load(verbose=verbose)
    except NativeUnavailable as exc:
        if name == "native":
            raise
        if not _warned:
            _warned = True
            warnings.warn(f"using the Python engine: {exc}", NativeUnavailableWarning, stacklevel=3)
        return "python", None
